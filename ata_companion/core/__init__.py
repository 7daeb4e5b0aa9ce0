"""The ATA algorithm, pure: no I/O, no clock, no logging; time is always an argument.

Paper symbols and their names here (each mapped once):

=============  =====================================================================
d_s            ``SensorModel.radar_range_m``
v_f            ``VehicleLimits.cruise_speed_m_s``
k_up           ``VehicleLimits.speed_up_factor``
w_max          ``VehicleLimits.max_yaw_rate_rad_s``
r_min          ``VehicleLimits.min_turn_radius_m`` (v_max / w_max); planned curves use
               ``MissionSpec.turn_radius_m`` (with a margin)
r_w            ``plan.transit_turn_radius_m`` (v_f / w_max, with the margin)
Q_k, L_k       ``CurvePlan.curve``, ``CurvePlan.curve.length_m``
Q'_k, rho      ``CurvePlan.grown``, ``MissionSpec.grow_distance_m``
Delta T_t      ``plan.transit_window_s``
Delta T_k      ``plan.spacing_window_s``
d_f, d_h       the gaps ahead and behind (``spacing.GapFilter``, ``AtaMachine``)
d_n            ``slot_m`` = L_k / n in ``AtaMachine._make_decision``
l_c            arc length from the reference point (``ClosedCurve`` s = 0)
L(n, k)        ``allocation.allocate``
bound (6)      ``plan.paper_bound_s``
=============  =====================================================================
"""
