"""The per-tick laws of the closed loop, compiled (numba), and their loops over trials.

Every law the closed loop applies each haptic tick is one scalar function here: the
heading wrap, the planar rotation and the composition x̂E = pose ∘ x̂H (``core.pose``),
the wall's penetration, push and force (``rendering.wall``), the slew limit
(``sensing.faults``), the quantizer (``sensing.sensors``), the paper's equation 2
(``estimators.smoothing``) and the running sums of the metrics (``loop.metrics``). The
loops over trials call them, and so do the public array functions of those modules: one
implementation of each law, as fast for one trial as for many.
"""

from __future__ import annotations

import numba
import numpy as np

# ---- scalar laws ---------------------------------------------------------------------


@numba.vectorize(["float64(float64)"], cache=True)
def wrap(angle):
    """An angle wrapped to (−π, π] [rad]; one already inside is returned unchanged (a
    ufunc: any shape, ``out=``)."""
    if abs(angle) < np.pi:  # inside already (the usual case, every tick)
        return angle
    return angle - 2 * np.pi * np.ceil((angle - np.pi) / (2 * np.pi))


@numba.njit(cache=True)
def maximum(a: float, b: float) -> float:
    """The larger of two numbers, NaN if either is (as ``np.maximum``)."""
    if a != a or b != b:
        return np.nan
    return a if a >= b else b


@numba.njit(cache=True)
def rotate_xy(cos: float, sin: float, x: float, y: float) -> tuple[float, float]:
    """(x, y) rotated about z by the angle whose cosine and sine are given."""
    return cos * x - sin * y, sin * x + cos * y


@numba.njit(cache=True)
def compose_one(px, py, cos, sin, height, lx, ly, lz) -> tuple[float, float, float]:
    """The world position of the platform-frame point (lx, ly, lz) for the platform at
    (px, py) turned by (cos, sin), its frame's origin at ``height``: x̂E = pose ∘ x̂H."""
    x, y = rotate_xy(cos, sin, lx, ly)
    return x + px, y + py, lz + height


@numba.njit(cache=True)
def depth_one(x: float, y: float, z: float, normal, wall_offset: float) -> float:
    """Δ = n·x − n·p_wall of one position (``wall_offset`` = n·p_wall)."""
    return (x * normal[0] + y * normal[1] + z * normal[2]) - wall_offset


@numba.njit(cache=True)
def push_one(depth: float, rate: float, stiffness: float, damping: float, limit: float) -> float:
    """|F| = Kve Δ + Bve Δ̇ while Δ > 0, in [0, limit]: a wall pushes and never pulls,
    and outside it nothing, however fast it is left."""
    push = stiffness * depth
    if damping != 0.0:
        push += damping * rate
        if depth <= 0.0:
            push = 0.0
    return max(min(push, limit), 0.0)


@numba.njit(cache=True)
def wall_force_one(push: float, normal_component: float) -> float:
    """One component of the rendered force F = −|F|·n."""
    return -(push * normal_component)


@numba.njit(cache=True)
def quantize_one(value: float, quantum: float) -> float:
    """The nearest multiple of ``quantum`` (a mid-tread quantizer; halves go to even)."""
    return np.rint(value / quantum) * quantum


@numba.vectorize(["float64(float64, float64)"], cache=True)
def quantize(value, quantum):
    """``quantize_one`` as a ufunc (any shape, broadcasting, ``out=``)."""
    return quantize_one(value, quantum)


@numba.njit(cache=True)
def equation_2_step(y: float, innovation: float, gain: float) -> float:
    """yM + K·(innovation): the paper's equation 2 given its innovation x̂M − yM."""
    return y + gain * innovation


@numba.njit(cache=True)
def equation_2(y: float, odometry: float, gain: float) -> float:
    """yM(i + 1) = yM(i) + K·(x̂M(i) − yM(i)): the paper's equation 2, one component."""
    return equation_2_step(y, odometry - y, gain)


@numba.njit(cache=True)
def minimum(a: float, b: float) -> float:
    """The smaller of two numbers, NaN if either is (as ``np.minimum``)."""
    if a != a or b != b:
        return np.nan
    return a if a <= b else b


@numba.njit(cache=True)
def speed_limited(vx: float, vy: float, max_speed: float) -> tuple[float, float]:
    """(vx, vy) scaled down to at most ``max_speed`` in norm (the platform's VM)."""
    scale = minimum(1.0, max_speed / maximum(np.sqrt(vx * vx + vy * vy), 1e-12))
    return vx * scale, vy * scale


@numba.njit(cache=True)
def centring_error_one(arm, centre, cos, sin, yaw, yaw_reference):
    """The centring error of one trial: R(ψ̂)(x̂H − c) in x and y [m] (``cos``, ``sin``
    those of ψ̂), −wrap(ψ̂ − ψ0) for the heading [rad]."""
    x, y = rotate_xy(cos, sin, arm[0] - centre[0], arm[1] - centre[1])
    return x, y, -wrap(yaw - yaw_reference)


@numba.njit(cache=True)
def velocity_law(ex, ey, eyaw, gain, yaw_gain, max_speed, max_yaw_rate):
    """The velocity command (vx, vy, ψ̇) of one centring error (ex, ey, eψ):
    v = sat_VM(k e_xy), ψ̇ = clip(kψ eψ, ±ψ̇max)."""
    vx, vy = speed_limited(gain * ex, gain * ey, max_speed)
    return vx, vy, minimum(maximum(yaw_gain * eyaw, -max_yaw_rate), max_yaw_rate)


# ---- loops over the trial axis -------------------------------------------------------


@numba.njit(cache=True)
def limit_speed_rows(velocity, max_speed, out):
    """``out`` (n, 2) = each row of ``velocity`` (n, 2) :func:`speed_limited`."""
    for i in range(velocity.shape[0]):
        out[i, 0], out[i, 1] = speed_limited(velocity[i, 0], velocity[i, 1], max_speed[i])


@numba.njit(cache=True)
def centring_error_rows(arm, centre, cos, sin, yaw, yaw_reference, out):
    """``out`` (n, 3) = each row's :func:`centring_error_one`."""
    for i in range(arm.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = centring_error_one(
            arm[i], centre, cos[i], sin[i], yaw[i], yaw_reference[i]
        )


@numba.njit(cache=True)
def velocity_command_rows(error, gain, yaw_gain, max_speed, max_yaw_rate, out):
    """``out`` (n, 3) = each row's :func:`velocity_law` of its centring error (n, 3)."""
    for i in range(error.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = velocity_law(
            error[i, 0], error[i, 1], error[i, 2], gain[i], yaw_gain[i], max_speed[i],
            max_yaw_rate[i],
        )  # fmt: skip


@numba.njit(cache=True)
def platform_command_rows(
    arm, centre, cos, sin, yaw, yaw_reference, gain, yaw_gain, max_speed, max_yaw_rate, out
):
    """``out`` (n, 3) = each row's :func:`velocity_law` of its :func:`centring_error_one`,
    in one pass."""
    for i in range(arm.shape[0]):
        ex, ey, eyaw = centring_error_one(arm[i], centre, cos[i], sin[i], yaw[i], yaw_reference[i])
        out[i, 0], out[i, 1], out[i, 2] = velocity_law(
            ex, ey, eyaw, gain[i], yaw_gain[i], max_speed[i], max_yaw_rate[i]
        )


@numba.njit(cache=True)
def rotate_rows(vector, cos, sin, out):
    """``out`` = each row of ``vector`` (n, 3) rotated about z by its (cos, sin)."""
    for i in range(vector.shape[0]):
        x, y = rotate_xy(cos[i], sin[i], vector[i, 0], vector[i, 1])
        out[i, 0], out[i, 1], out[i, 2] = x, y, vector[i, 2]


@numba.njit(cache=True)
def rotate_back_rows(vector, cos, sin, out):
    """``out`` = R(−ψ)·``vector`` for each row's heading (cos, sin)."""
    for i in range(vector.shape[0]):
        x, y = rotate_xy(cos[i], -sin[i], vector[i, 0], vector[i, 1])
        out[i, 0], out[i, 1], out[i, 2] = x, y, vector[i, 2]


@numba.njit(cache=True)
def compose_rows(pose, height, local, offset, cos, sin, out, heading_given):
    """``out`` = pose ∘ (``local`` + ``offset``) for each row. With ``heading_given``
    the poses' (cos, sin) are read from ``cos`` and ``sin``; without, they are computed
    and written there, for the rest of the engine's tick."""
    for i in range(pose.shape[0]):
        if not heading_given:
            cos[i], sin[i] = np.cos(pose[i, 2]), np.sin(pose[i, 2])
        out[i, 0], out[i, 1], out[i, 2] = compose_one(
            pose[i, 0], pose[i, 1], cos[i], sin[i], height,
            local[i, 0] + offset[0], local[i, 1] + offset[1], local[i, 2] + offset[2],
        )  # fmt: skip


@numba.njit(cache=True)
def depth_rows(position, normal, wall_offset, out):
    """Δ of each row of ``position`` (n, 3) against its wall."""
    for i in range(position.shape[0]):
        out[i] = depth_one(
            position[i, 0], position[i, 1], position[i, 2], normal[i], wall_offset[i]
        )


@numba.njit(cache=True)
def push_rows(depth, rate, stiffness, damping, limit, out):
    """|F| of each trial (``push_one``)."""
    for i in range(depth.shape[0]):
        out[i] = push_one(depth[i], rate[i], stiffness[i], damping[i], limit[i])


@numba.njit(cache=True)
def wall_force_rows(push, normal, out):
    """F = −|F|·n of each trial, (n, 3)."""
    for i in range(push.shape[0]):
        for j in range(3):
            out[i, j] = wall_force_one(push[i], normal[i, j])


@numba.njit(cache=True)
def render_rows(ee, normal, offset, stiffness, damping, limit, period, last, depth, push, force):
    """One tick of the wall for every trial: Δ, Δ̇ (from the last tick's Δ, where damped),
    |F| and F, in place."""
    for i in range(ee.shape[0]):
        d = depth_one(ee[i, 0], ee[i, 1], ee[i, 2], normal[i], offset[i])
        rate = 0.0
        if damping[i] != 0.0:
            rate = (d - last[i]) / period
            last[i] = d
        depth[i] = d
        push[i] = push_one(d, rate, stiffness[i], damping[i], limit[i])
        for j in range(3):
            force[i, j] = wall_force_one(push[i], normal[i, j])


@numba.njit(cache=True)
def slew_rows(force, last, max_step):
    """|F(i) − F(i−1)| ≤ ``max_step`` for every trial: a larger change is scaled down to
    it along its own direction; ``last`` becomes the force sent, in place."""
    for i in range(force.shape[0]):
        c0, c1, c2 = force[i, 0] - last[i, 0], force[i, 1] - last[i, 1], force[i, 2] - last[i, 2]
        size = c0 * c0 + c1 * c1 + c2 * c2
        if size > max_step * max_step:
            scale = max_step / max(np.sqrt(size), max_step)  # ≤ 1: the scale of the change
            force[i, 0] = last[i, 0] + c0 * scale
            force[i, 1] = last[i, 1] + c1 * scale
            force[i, 2] = last[i, 2] + c2 * scale
        last[i, 0], last[i, 1], last[i, 2] = force[i, 0], force[i, 1], force[i, 2]


@numba.njit(cache=True)
def quantize_rows(value, quantum, out):
    """``quantize_one`` of every element of a (n, 3) array (a strided view too)."""
    for i in range(value.shape[0]):
        for j in range(value.shape[1]):
            out[i, j] = quantize_one(value[i, j], quantum)


@numba.njit(cache=True)
def equation_2_rows(y, odometry, gain, heading, out):
    """Equation 2 for every row of ``y`` (n, d); ``gain`` has 1 or n rows and 1 or d
    columns. Component ``heading`` (−1: none) is a heading: its innovation and its result
    are wrapped, so that it is smoothed the short way round."""
    for i in range(y.shape[0]):
        gi = i if gain.shape[0] > 1 else 0
        for j in range(y.shape[1]):
            k = gain[gi, j if gain.shape[1] > 1 else 0]
            if j == heading:
                out[i, j] = wrap(equation_2_step(y[i, j], wrap(odometry[i, j] - y[i, j]), k))
            else:
                out[i, j] = equation_2(y[i, j], odometry[i, j], k)


@numba.njit(cache=True)
def jump_rows(force, last, jump_max, started):
    """The largest |F − F(previous tick)| so far of each row of ``force`` (n, 3), into
    ``jump_max`` (n,), in place (from the second tick on, ``started``); ``force`` is
    kept in ``last`` for the next tick. A NaN makes the maximum NaN, as numpy's would."""
    for i in range(force.shape[0]):
        if started:
            d0 = force[i, 0] - last[i, 0]
            d1 = force[i, 1] - last[i, 1]
            d2 = force[i, 2] - last[i, 2]
            jump_max[i] = maximum(jump_max[i], np.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
        for j in range(3):
            last[i, j] = force[i, j]


@numba.njit(cache=True)
def magnitude_rows(vectors, out):
    """|v| of each row of ``vectors`` (n, 3), into ``out`` (n,)."""
    for i in range(vectors.shape[0]):
        out[i] = np.sqrt(vectors[i, 0] ** 2 + vectors[i, 1] ** 2 + vectors[i, 2] ** 2)


@numba.njit(cache=True)
def fold_tick(
    ee_estimate, ee_true, pose, depth_rendered, normal, wall_offset,
    error_sq_sum, error_sq_max, depth_true_max, depth_rendered_max, lever_sq_max, depth_row,
    force_magnitude, force_row, started, observed, device_force, ee_prev, force_prev,
    energy, energy_max,
):  # fmt: skip
    """One tick of ``metrics.StreamingMetrics``, in place.

    The running sums and maxima: the estimation error |x̂E − xE|², the true n·xE (the
    wall offset is taken off at the end), the rendered Δ, the lever |xE − platform|²;
    the true penetration n·xE − offset and |F| into this tick's rows. When ``observed``,
    the passivity observer: E += F(previous tick)·(xE − xE(previous tick)), the held
    force's work (from the second tick on, ``started``); then the force applied
    to the hand, R(ψ)·F_dev, and the hand's position are kept for the next tick. A NaN
    anywhere makes its maximum NaN, as ``np.maximum`` would.
    """
    for i in range(ee_true.shape[0]):
        e0 = ee_estimate[i, 0] - ee_true[i, 0]
        e1 = ee_estimate[i, 1] - ee_true[i, 1]
        e2 = ee_estimate[i, 2] - ee_true[i, 2]
        error = e0 * e0 + e1 * e1 + e2 * e2
        error_sq_sum[i] += error
        error_sq_max[i] = maximum(error_sq_max[i], error)
        along = depth_one(ee_true[i, 0], ee_true[i, 1], ee_true[i, 2], normal[i], 0.0)
        depth_true_max[i] = maximum(depth_true_max[i], along)
        depth_row[i] = along - wall_offset[i]
        depth_rendered_max[i] = maximum(depth_rendered_max[i], depth_rendered[i])
        l0, l1 = ee_true[i, 0] - pose[i, 0], ee_true[i, 1] - pose[i, 1]
        lever_sq_max[i] = maximum(lever_sq_max[i], l0 * l0 + l1 * l1)
        force_row[i] = force_magnitude[i]
        if not observed:
            continue
        if started:
            work = force_prev[i, 0] * (ee_true[i, 0] - ee_prev[i, 0])
            work += force_prev[i, 1] * (ee_true[i, 1] - ee_prev[i, 1])
            work += force_prev[i, 2] * (ee_true[i, 2] - ee_prev[i, 2])
            energy[i] += work
            energy_max[i] = maximum(energy_max[i], energy[i])
        x, y = rotate_xy(
            np.cos(pose[i, 2]), np.sin(pose[i, 2]), device_force[i, 0], device_force[i, 1]
        )
        force_prev[i, 0], force_prev[i, 1], force_prev[i, 2] = x, y, device_force[i, 2]
        for j in range(3):
            ee_prev[i, j] = ee_true[i, j]


# ---- the step laws of one tick -------------------------------------------------------
#
# Each is ``law(tick, time_s, *args)``, where ``args`` are the arrays (and numbers) its
# component bound once at the start of a run. The loop's compiled tick
# (:mod:`mhi_mujoco.loop.compiled`) calls the laws of a run's components in the order of
# the Python tick (``ClosedLoop._ticker``), in one compiled call; each calls the same
# scalar laws and row loops as that component's Python method, in the same order, so
# that both paths give the same bits. A plug-in's law (``compiled_law`` of a sensor, an
# estimator or a renderer) has the same form.

# ---- step laws: sensors --------------------------------------------------------------


@numba.njit(cache=True)
def due(tick, every, new):
    """``sensing.base.sample_due`` (which stays plain Python: the quick commands import
    it without numba): whether a sensor sampling every ``every`` ticks
    samples now; on the tick after a sample its ``new`` flags are cleared."""
    if tick % every == 0:
        return True
    if (tick - 1) % every == 0:
        new[:] = False
    return False


@numba.njit(cache=True)
def quiet_law(tick, time_s, warnings):
    """A guard: whether MuJoCo has warned about no trial since the last check (its
    warning counters, (n, k), are all zero)."""
    for i in range(warnings.shape[0]):
        for j in range(warnings.shape[1]):
            if warnings[i, j] != 0:
                return False
    return True


@numba.njit(cache=True)
def healthy(qpos, qvel, warnings, max_speed):
    """Whether no trial diverged: every state finite, every speed at most
    ``max_speed``, no MuJoCo warning counted (``physics.failures.divergence_causes``
    finds none exactly then)."""
    for i in range(qpos.shape[0]):
        for j in range(qpos.shape[1]):
            if not np.isfinite(qpos[i, j]):
                return False
        for j in range(qvel.shape[1]):
            if not np.isfinite(qvel[i, j]) or abs(qvel[i, j]) > max_speed:
                return False
        for j in range(warnings.shape[1]):
            if warnings[i, j] != 0:
                return False
    return True


@numba.njit(cache=True)
def encoders_law(tick, time_s, source, quantum, reading):
    """``Encoders.sense``: x̂H, the arm's position quantized to δH, every tick."""
    quantize_rows(source, quantum, reading)


@numba.njit(cache=True)
def next_draw(noise, count):
    """The index of this sample's noise draw (a sensor's draws, (n, samples, 3), are
    used in turn), −1 without noise; counts the sample."""
    draw = count[0] % noise.shape[1] if noise.shape[1] > 0 else -1
    count[0] += 1
    return draw


@numba.njit(cache=True)
def odometry_law(
    tick, time_s, every, pose, drift, noise, count, quantum, wrap_yaw, held, new, held_time
):
    """``Odometry.sense`` without dead reckoning: every ``every`` ticks, the true pose
    plus its drift and its noise draw, quantized (the heading wrapped), held."""
    if not due(tick, every, new):
        return
    draw = next_draw(noise, count)
    for i in range(pose.shape[0]):
        for j in range(3):
            measured = pose[i, j] + drift[i, j] * time_s
            if draw >= 0:
                measured = measured + noise[i, draw, j]
            held[i, j] = quantize_one(measured, quantum[j])
        if wrap_yaw:
            held[i, 2] = wrap(held[i, 2])
        new[i] = True
        held_time[i] = time_s


@numba.njit(cache=True)
def wheel_law(tick, time_s, every, pose, quantum, rate, counts, noise, count, value, new):
    """``WheelVelocity.sense``: every ``every`` ticks, the change of the quantized
    counts over the period (``rate`` = quantum / period), plus its noise draw, held."""
    if not due(tick, every, new):
        return
    draw = next_draw(noise, count)
    for i in range(pose.shape[0]):
        for j in range(3):
            now = np.rint(pose[i, j] / quantum[j])
            value[i, j] = (now - counts[i, j]) * rate[j]
            counts[i, j] = now
            if draw >= 0:
                value[i, j] = value[i, j] + noise[i, draw, j]
        new[i] = True


# ---- estimators ------------------------------------------------------------------------


@numba.njit(cache=True)
def hold_law(tick, time_s):
    """``raw``: the held odometry as it is (its output is the odometry itself)."""


@numba.njit(cache=True)
def smoother_law(tick, time_s, y, odometry, gain):
    """``smoother``: the paper's equation 2 in place, the heading the short way round."""
    equation_2_rows(y, odometry, gain, 2, y)


@numba.njit(cache=True)
def gather_law(tick, time_s, source, trials, buffer):
    """A group's rows of a source, copied into its buffer (``np.take``)."""
    for k in range(trials.shape[0]):
        for j in range(source.shape[1]):
            buffer[k, j] = source[trials[k], j]


@numba.njit(cache=True)
def gather_flags_law(tick, time_s, source, trials, buffer):
    """A group's entries of a per-trial flag or number, (n,), copied into its buffer."""
    for k in range(trials.shape[0]):
        buffer[k] = source[trials[k]]


@numba.njit(cache=True)
def scatter_law(tick, time_s, output, trials, out):
    """A group's estimated poses into the bank's rows."""
    for k in range(trials.shape[0]):
        for j in range(output.shape[1]):
            out[trials[k], j] = output[k, j]


# ---- compose, render, protect, command -------------------------------------------------


@numba.njit(cache=True)
def compose_law(tick, time_s, estimate, height, reading, arm_base, cos, sin, ee):
    """x̂E = pose ∘ (arm offset + x̂H), and the heading's cos and sin."""
    compose_rows(estimate, height, reading, arm_base, cos, sin, ee, False)


@numba.njit(cache=True)
def wall_law(
    tick, time_s, ee, normal, offset, stiffness, damping, limit, period, last, depth, push, force
):
    """``WallRenderer.render``: the flat wall's force on x̂E."""
    render_rows(ee, normal, offset, stiffness, damping, limit, period, last, depth, push, force)


@numba.njit(cache=True)
def age_law(tick, time_s, held_time, age):
    """How old the pose the held odometry reports is, per trial [s]."""
    for i in range(age.shape[0]):
        age[i] = time_s - held_time[i]


@numba.njit(cache=True)
def slew_law(tick, time_s, force, last, max_step):
    """``Safety.protect`` with odometry that cannot go stale: the slew limit alone."""
    slew_rows(force, last, max_step)


@numba.njit(cache=True)
def command_law(tick, time_s, force, cos, sin, arm_ctrl):
    """The force in the device frame, R(−ψ̂) F, into the arm's controls."""
    rotate_back_rows(force, cos, sin, arm_ctrl)


@numba.njit(cache=True)
def hand_law(tick, time_s, target, hand_ctrl):
    """The hand's servos pull towards the operator's script at this tick."""
    for i in range(target.shape[0]):
        for j in range(target.shape[1]):
            hand_ctrl[i, j] = target[i, j]


# ---- record ----------------------------------------------------------------------------


@numba.njit(cache=True)
def metrics_law(
    tick, time_s, force, magnitude, force_last, jump_max, ee, ee_true, pose, depth, normal,
    wall_offset, error_sq_sum, error_sq_max, depth_true_max, depth_rendered_max,
    lever_sq_max, depth_rows, force_rows, device_force, ee_prev, force_prev, energy,
    energy_max, holds, phase, holding_rows,
):  # fmt: skip
    """``StreamingMetrics.update`` as the recorder calls it on a flat wall: |F|, the
    force's largest step, the running sums (``fold_tick``) and the script's hold."""
    magnitude_rows(force, magnitude)
    started = tick > 0
    jump_rows(force, force_last, jump_max, started)
    fold_tick(
        ee, ee_true, pose, depth, normal, wall_offset, error_sq_sum, error_sq_max,
        depth_true_max, depth_rendered_max, lever_sq_max, depth_rows[tick], magnitude,
        force_rows[tick], started, True, device_force, ee_prev, force_prev, energy, energy_max,
    )  # fmt: skip
    for i in range(phase.shape[0]):
        holding_rows[tick, i] = holds[phase[i]]


@numba.njit(cache=True)
def all_finite(values):
    """Whether every element of ``values`` (n, 3) is finite (one sum: a finite array
    cannot sum to NaN or Inf)."""
    total = 0.0
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            total += values[i, j]
    return np.isfinite(total)


@numba.njit(cache=True)
def finite_law(tick, time_s, values):
    """A guard: :func:`all_finite` of the estimators' poses."""
    return all_finite(values)
