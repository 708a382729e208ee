"""The valve-modelling chapter as a component library (issue 6): pure compiled kernels.

One module per component, each documenting the chapter equations (Eq. 2.x) it
implements and how the garbled text extraction was read. Parameters are plain
floats or flat float arrays in SI units; pressures are relative to the tank
(gauge) unless a kernel says otherwise, and every kernel is a numba ``@kernel``.

=========================  ==============================================================
module                     what
=========================  ==============================================================
``geometry``               control-edge areas: sharp spool, conical poppet (cone at poppet
                           or at seat), triangular and rectangular grooves, circular holes
                           (Eq. 2.30-2.36), the area change of a poppet (Eq. 2.41)
``damping``                damping orifice (Eq. 2.42-2.46), damping piston (Eq. 2.47-2.50)
``relief_spool``           single-stage spool relief valve (Eq. 2.61-2.74)
``relief_poppet``          conical-poppet relief valve, optional impulse flange
                           (Eq. 2.31, 2.37-2.41, 2.51-2.60)
``pressure_reducing``      single-stage pressure reducing valve (Eq. 2.75-2.87)
``flow_control_2way``      two-way flow control valve with pressure compensator, the small
                           intermediate volume eliminated (Eq. 2.88-2.100)
``flow_control_3way``      three-way flow control valve (Eq. 2.101-2.104)
``counterbalance``         counterbalance valve with pilot ratio (Eq. 2.105-2.109)
``directional``            4/3 valve with a selectable geometry per control edge
                           (Eq. 2.110-2.112 with 2.30-2.36)
``solenoid``               pilot operation by a proportional solenoid (Eq. 2.113-2.119)
``accumulator``            bladder accumulator with polytropic gas (Eq. 2.120-2.124)
``semi_empirical``         Ct/Cv orifices, Cv-tau directional valve, C1-C2-Cdyna relief valve
                           and their identification (Eq. 2.125-2.135)
``table_restriction``      a restriction given by a manufacturer's Q(dp) or Kv table
=========================  ==============================================================
"""
