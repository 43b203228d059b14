"""Every iteration cap, tolerance and sample count of time scaling, in one place.

Rules: the other modules of :mod:`trajectory.retime` read these names through this module
(``tuning.NAME`` at call time), never copy a number; a value here is a design choice with its
reason next to it. Units: ratios are relative to a limit (1 = at the limit) unless stated.
"""

from __future__ import annotations

from typing import Any

# ----------------------------------------------------------------------------- shared

#: Cached casadi problems kept by :data:`trajectory.retime.DEFAULT_CACHE`.
DEFAULT_CACHE_SIZE = 32
#: At most this many uniform stretches until ``check`` passes (each multiplies the time by the
#: exact factor the check reports, so one or two suffice; the cap ends a pathological loop).
STRETCH_ROUNDS = 60
#: A stretch factor this close to 1 is applied with the margin ``STRETCH_MARGIN_FINE`` ...
STRETCH_FINE_BELOW = 1e-6
STRETCH_MARGIN_FINE = 1e-12
#: ... a larger one with ``STRETCH_MARGIN`` (rounding in the check's extrema).
STRETCH_MARGIN = 1e-9

# ----------------------------------------------------------------------------- knots mode

#: IPOPT options of the knot-time NLP.
KNOT_IPOPT: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-9,
    "acceptable_tol": 1e-7,
    "max_iter": 300,
    # monotone: one factorization per iteration; "adaptive" took about 3x the iterations and 6x
    # the time on 100 waypoints (same result)
    "mu_strategy": "monotone",
    "mu_init": 1e-2,  # the default 0.1 declared the anchors' c1 problem infeasible
    "constr_viol_tol": 1e-9,
}
#: At most this many knot NLP solves (the first plus position-hull rounds).
KNOT_ROUNDS = 3
#: The initial guess counts as feasible below this dynamic ratio above 1.
GUESS_TOL = 1e-9
#: A solution whose position ratio exceeds 1 by this gets the hull rows imposed.
POSITION_TOL = 1e-9
#: continuity="c2": the exact position rows aim this share of the range inside the limits.
POSITION_MARGIN = 1e-8
#: A segment that leaves the position limits by this is forced into the hull rows.
HULL_FORCE_TOL = 1e-12
#: A solution within this dynamic ratio above 1 is stretched and accepted.
KNOT_ACCEPT = 1e-3
#: Largest knots-mode IPOPT problem (``"c2"``; ``"c1"``'s fallback), segments x joints, refused
#: before anything is built (its NLP has about 5 variables and 13 rows per segment and joint;
#: this bound keeps it near 1 GB).
KNOTS_MAX_SEGMENT_JOINTS = 12_000
#: ``"c1"`` problems from this many segment-joints use the barrier method (linear in the
#: knots); smaller ones IPOPT, which is as fast there and converges on every seeded case
#: (the barrier method converges on 79 of 80 tiny seeded cases, 3-12 knots, 1-6 joints).
KNOTS_BARRIER_FROM = 500
#: Largest ``"c1"`` problem (the barrier method), segments x joints, refused before anything is
#: built: its arrays take about 3 kB per segment-joint, so this bound keeps the peak near 1 GB.
KNOTS_C1_MAX_SEGMENT_JOINTS = 300_000
#: Knots ``"c1"`` barrier method (:mod:`trajectory.retime.knots_ipm`): the feasible guess is
#: stretched by ``1 + this`` so that every row is strictly inside ...
IPM_START_STRETCH = 1e-6
#: ... the barrier weight starts here (the objective is Σ T / mean T, about the number of
#: segments) ...
IPM_MU_INIT = 1e-2
#: ... falls by this factor (or to μ^1.5 when that is smaller) after each centring ...
IPM_MU_FACTOR = 0.2
#: ... and stops here: the duality gap is about rows × μ, about 1e-7 of the duration.
IPM_MU_FINAL = 1e-9
#: μ falls when the barrier problem's error (Lagrangian gradient, complementarity) is below
#: this multiple of μ (IPOPT's κ_ε).
IPM_CENTRED = 10.0
#: At the final μ, an error below this for more than this many steps is accepted (IPOPT's
#: acceptable_tol and acceptable_iter; the duals of nearly degenerate rows converge slowly).
IPM_ACCEPTABLE = 1e-6
IPM_ACCEPTABLE_STEPS = 10
#: Multipliers are kept within this factor of μ / c (IPOPT's κ_Σ).
IPM_DUAL_SPREAD = 1e10
#: A segment whose step length fell below this gets its Hessian diagonal scaled by 1 + d,
#: d = max(this minimum, 10 d) (Levenberg-Marquardt per segment); a longer step: d / 10.
IPM_DAMP_BELOW = 0.1
IPM_DAMP_MIN = 1e-2
#: Hessian shifts tried (each 10× the last) until the Newton system is positive definite.
IPM_SHIFTS = 40
#: Knots whose speed factor σ is at least this (and rising) take their Newton steps on log σ
#: (a segment retimed by c is the same curve at speeds σ / c: in logs that valley is
#: straight); the others on σ (the bound's curvature holds a σ falling toward 0).
IPM_LOG_SPEED_FROM = 1.0
#: Newton steps in all (10 000 waypoints take about 85; seeded 20-40-knot moves up to 80).
IPM_MAX_STEPS = 200
#: Step-length halvings per line search; a segment's length below this share is 0.
IPM_BACKTRACKS = 60
IPM_MIN_STEP = 1e-12
#: Bisection steps on a single segment's duration (halves the bracket each step).
BISECTION_STEPS = 80
#: Shortest segment duration, as a share of the initial total (keeps 1/T finite).
MIN_DURATION_SHARE = 1e-9

# ----------------------------------------------------------------------------- path mode

#: Largest path speed ṡ considered (the path parameter is the input's time, so this is
#: "1000 times faster than the input"); only reached where the path does not move at all.
SPEED_CAP = 1.0e3
#: Fractions of each grid interval where the velocity bound is sampled (velocity_bounds).
VEL_POINTS = (0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875)
#: Node values of the velocity bound further apart than this ratio are "lopsided".
VEL_RATIO = 4.0
#: Intervals whose bound tightening would lose more than this get exact rows instead ...
VEL_ROW_LOSS = 1e-2
#: ... at these fractions (rows are zero, trivially satisfied, in the other intervals).
VEL_ROW_POINTS = (0.25, 0.5, 0.75)
#: Fractions of each interval where the acceleration limit is imposed (ends always).
ACC_POINTS = (0.0, 0.5, 1.0)
#: Solve again with refined rows while the exact check needs a stretch above this.
REFINE_ABOVE = 1e-3
#: At most this many LP solves (the first plus refinements).
LP_ROUNDS = 2
#: Joints per interval with an acceleration row at interior fractions (most bulging ones).
MID_JOINTS = 3
#: Sub-samples per grid interval for the dense velocity check (besides the exact roots).
VEL_SUBSAMPLES = 8
#: Relative slack on the boundary speeds and implied acceleration bounds (rounding).
BOUND_TOL = 1e-9
#: Reachability sweeps: a row coefficient below this share of the row's other one is zero ...
REACH_ZERO = 1e-12
#: ... and a controllable set empty by less than this (relative) is rounding, not empty.
REACH_SLACK = 1e-9
#: Policy rounds of one sweep (re-chosen pieces) before the plain loop finishes it.
REACH_POLICY_ROUNDS = 30
#: Re-splits of the rows that break the lattice, through the last solution (the first split,
#: through the relaxed solution, gets most of the way: measured on the issue-13 paths, a
#: second and third re-split raise Σ b by < 0.1% each).
REACH_SPLITS = 1
#: ... stopped early when a re-split raises Σ b by less than this share.
REACH_SPLIT_GAIN = 1e-6
#: The automatic grid (``gridpoints`` not given): at least this many points ...
GRID_MIN_POINTS = 3000
#: ... and this many intervals per path segment (the profile's duration converges as 1/N:
#: s̈ is constant per interval and the limits hold at both ends of each).
GRID_PER_SEGMENT = 48
#: The automatic grid under a jerk limit (the NLP's cost grows faster than N).
JERK_GRID_MIN_POINTS = 500
JERK_GRID_PER_SEGMENT = 8
#: Share of the grid placed by the acceleration time scale (make_grid; the rest uniformly).
GRID_ACC_SHARE = 0.8
#: Samples per path segment of that time scale (make_grid).
GRID_SAMPLES = 32

# ----------------------------------------------------------------------------- path jerk NLP

#: IPOPT options of the jerk-limited path NLP.
JERK_IPOPT: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-6,  # the result is verified and stretched anyway; 1e-8 costs ~20% more
    "acceptable_tol": 1e-4,
    "max_iter": 3000,  # near-duplicate waypoints need ~1000
    "mu_strategy": "monotone",  # fewer iterations than adaptive on this problem
    "min_refinement_steps": 0,  # back-solves dominate; refine only when the residual asks
    # Start near the LP profile (first solve, zero multipliers) or the previous solution (a
    # solve with re-filled slots, its multipliers).
    "warm_start_init_point": "yes",
    "mu_init": 1e-4,
    "warm_start_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}
#: Fractions of the first and last interval where acceleration and jerk are also imposed.
END_FRACTIONS = (0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875)
#: Joints per row family and node (or interval) in the jerk NLP: the tightest ones there.
JERK_SLOTS = 2
#: Solve again with re-filled slots while a joint outside them exceeds its limit by this.
JERK_SLOT_TOL = 1e-6
#: At most this many jerk NLP solves (the first plus re-filled slots).
JERK_ROUNDS = 3
#: The first slot choice takes the path jerk as the largest of this many intervals each side.
JERK_WINDOW = 3
#: Shortest interval duration in the jerk NLP, as a share of the LP profile's.
JERK_MIN_H_SHARE = 1e-9
#: Sub-samples per interval of the dense check after the jerk NLP.
JERK_CHECK_SUBSAMPLES = 64
#: A path acceleration jump at a knot above this share of the path's scale is "not C2".
C2_JUMP_TOL = 1e-6
