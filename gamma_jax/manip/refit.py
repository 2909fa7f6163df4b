"""The refit: psi = (axis, origin) fitted to where the grasp point really went, as GAMMA does between segments.

Loss (the paper's): `1/H sum_h sum_l C[h, l] |P_actual_h - P_plan_l(psi)|`, C the optimal one-to-one assignment
(Hungarian, `gamma_jax.assignment.solve`) of the H actual points to the L planned ones, recomputed as psi changes.
Minimised by Adam (optax, cosine-decayed step) in a `lax.scan`; the whole refit jits and `vmap`s over trials.

Choices (what the paper leaves open)
- P_plan(psi): the path of the grasp point's start `s` under psi (`gamma_jax.kinematics.joint_trajectory`) at L
  evenly spaced displacements spanning the range of the actual points' displacements under psi
  (`planner.joint_progress`; 0, the start, always included), widened by `span_margin` of its width at each end.
  So the L points cover the actual motion whatever psi is (a wrong psi is never fitted to a path shorter than the
  real one), and densely: L >= (1 + 2 span_margin) H is required (C is one-to-one: planned points sparser than
  the actual ones force mismatches; with L = 64 for H = 48 over 60 deg the noise-free loss floor was 1.5 cm).
  The displacements and C are recomputed from the current psi every `assign_every` steps (the Hungarian solve
  is the cost: ~3-5 ms a 48 x 128 matrix on one CPU core) and held fixed (stop_gradient) in between.
- `refine_within_cell` (default on): each actual point is measured to the nearest point of its matched planned
  point's cell (the path within half a spacing of it, from the current psi) instead of to the sample itself. C is
  still the paper's Hungarian assignment; this removes the sampling's quantisation (a quarter spacing on average,
  whose tangential pull biased the noise-free axis by 1-4 deg). Off: the paper's loss exactly.
- Parameters: the axis (retracted to the unit sphere after every step), the origin (moved along the axis to the
  start's foot after every step: the axis then tilts about the start's circle's centre, decoupled from the
  origin), and the start `s` itself (initialised at the recorded start, which is as noisy as every other point).
- Points: pass every grasp-point position recorded since the trial's start (a fixed-size buffer padded with
  `valid = False`) and the trial's start point. Points fix a circle's plane badly about its chord (a tilt there
  moves an arc's points by its sagitta only): with 2 mm RMS noise an optimal least-squares circle fit gets
  (median / p90 axis error) 1.3 / 3.5 deg from a 35 deg arc of 30 points at 0.4 m, 0.3 / 0.65 deg from 70 deg of
  40 (2 mm on each axis: 2.3 / 5.9 and 0.6 / 1.3). This refit's L1 loss is at its own floor after ~400 steps
  (1000 give the same axes). So a trial-long arc, not one 10-30 deg segment, is what gets a door's axis to ~1 deg.
- Joint type (`redecide_type`): the given type is fitted from the given psi; the other moving type from the data
  (prismatic: the chord from the start to the farthest point; revolute: the circle through the start, a middle and
  the farthest point, refused beyond `max_radius_factor` x the chord), oriented so that the recorded motion has
  the same sign of displacement as under the given psi (the opening direction keeps its meaning). The other type
  is kept only when its final loss is below `switch_to_prismatic` (0.85) or `switch_to_revolute` (0.7) x the
  given type's and lower by `switch_abs`. Measured (2 mm RMS noise, 8 trials each): 10 deg door arcs and 5 cm
  drawer slides are ambiguous (loss ratios 0.73-1.21 either way: no switch, correctly); 30 deg door arcs with a
  prismatic prior give 0.35-0.41 (switch); 15 cm drawer slides with a revolute prior 0.65-0.87 (a circle does
  not flatten itself to a line in 300 steps), while a line on a correct 10 deg door arc stays >= 0.94 — hence
  the asymmetric thresholds. Short motions keep the prior type; the trial-long buffer decides later.
- Degenerate input: no valid point, a STATIC given type, or no valid point farther than `min_motion` from the
  start returns psi unchanged (`moved = False`); no NaN anywhere (safe norms, finite assignment costs).

Robustness (issue 13: the refit must not worsen a good estimate; `paper()`: all off, the paper's loss bit for bit)
- MAP prior (`prior_penalty`): the loss gets bounded costs for leaving the prior psi_0 (the network's estimate,
  `prior`): `w d^2 / (d^2 + s^2)` of the axis angle's sine and of the origin line's offset, a constant for a type
  change. Bounded, so the prior is worth at most w of mean residual: data that explain the points better by more
  than that (a long clean arc) override it at any distance, while the small gains of tilting toward noise, a
  short arc's or a sliding contact's (~0.1 mm for degrees), do not. A quadratic prior cannot do both: 1 - |u.u0|
  strong enough to hold a 10 deg arc held a 70 deg one 1.4-9 deg off a 20 deg-wrong start.
  The bounded cost makes the objective non-convex (a fit started at psi_0 can stay in the prior's well while the
  data lie far outside it), so the given type is also fitted to the data alone from the data's own circle or line
  (`prior_free_start`, initialised as the other type's fit is) and the fit with the lower MAP objective is kept.
  The paper's loss is a mean over the n points so far; against it the prior's weight falls as 1/n past one segment
  (`prior_reference_points`, `prior_strength`), as a fixed prior does against a likelihood summed over n points:
  a long track outweighs a wrong estimate sooner than a short one.
- Acceptance (`holdout_fraction`): the same refit run on all but the latest points must predict those better
  (`path_residual`, by `accept_ratio` and `accept_abs`) than the psi given, else psi is kept (`accepted = False`).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import optax

from gamma_jax import assignment
from gamma_jax.kinematics import joint_trajectory, safe_norm, safe_normalize
from gamma_jax.manip.planner import joint_progress
from gamma_jax.manip.prior import holdout_masks, path_residual, prior_penalty, prior_strength
from gamma_jax.manip.types import JointEstimate, RefitResult
from gamma_jax.types import JointType

__all__ = ["RefitConfig", "refit", "refit_jit", "refit_batch", "refit_loss", "refit_plan_points", "matched_loss",
           "prior_penalty", "prior_strength", "path_residual", "holdout_masks"]


@dataclasses.dataclass(frozen=True)
class RefitConfig:
    """Settings of the refit (static under jit). Lengths in the units of the points (metres here)."""

    steps: int = 400  # Adam steps of each fit
    learning_rate: float = 0.02  # peak step: ~1.1 deg of axis, 2 cm of origin a step at first
    final_lr_fraction: float = 0.01  # cosine decay to this fraction of the peak
    num_plan_points: int = 128  # L, planned points matched to the actual ones (>= (1 + 2 span_margin) H)
    assign_every: int = 10  # steps between recomputing the assignment and the planned displacements
    span_margin: float = 0.1  # planned displacements cover the actual range widened by this at each end
    min_motion: float = 5e-3  # below this farthest distance from the start, nothing to refit: psi unchanged
    adam_b2: float = 0.999  # Adam's second-moment decay
    refine_within_cell: bool = True  # measure each pair to its planned point's cell of the path, not its sample
    redecide_type: bool = True  # also fit the other moving type; keep it only when clearly better
    switch_to_prismatic: float = 0.85  # ... a line kept when its loss < this x the circle's
    switch_to_revolute: float = 0.7  # ... a circle kept when its loss < this x the line's (circles overfit lines)
    switch_abs: float = 1e-4  # ... and lower by at least this (length units)
    max_radius_factor: float = 20.0  # revolute alternative refused when its circle is this x wider than the chord
    batch_chunk: int = 0  # refit_batch: 0 vmaps the whole batch; k > 0 vmaps k trials at a time (lax.map)
    # MAP prior toward the network's estimate (all 0: the paper's loss). Chosen on validation, refit-map-origin-type10
    # in experiments/results/ablate_refit/: 86 trials, success 74 % (the paper's loss) -> 80 %, 77 % open loop.
    prior_axis_weight: float = 0.002  # (length units) what leaving the prior's axis costs at most
    prior_axis_scale: float = 0.05  # ... (rad) the axis cost's width: w d^2 / (d^2 + scale^2), d the angle's sine
    prior_origin_weight: float = 0.001  # ... (length units) what leaving the prior's origin line costs (revolute)
    prior_origin_scale: float = 0.05  # ... (length units) its width, d the line's distance at the start's foot
    prior_type_cost: float = 0.01  # ... (length units) what a type other than the prior's costs (> the two above)
    prior_free_start: bool = True  # ... also fit the data alone from psi and keep the lower MAP objective
    prior_reference_points: int = 8  # ... > 0: the prior's weights hold for this many points (one segment) and
    # scale as 1/n past them (a likelihood summed over n points against a fixed prior); 0: the same weight at any n.
    # On validation (experiments/results/ablate_refit/: 86 trials) 81 % against 80 % with a constant weight, and
    # unlike it, it frees a 15 deg / 10 cm wrong estimate on a 45 deg pull (tests/manip/test_execute.py).
    holdout_fraction: float = 0.0  # acceptance: > 0 holds out this fraction of the latest points (0: off)
    accept_ratio: float = 0.9  # ... accepted when the held-out residual of the early fit < this x the given psi's
    accept_abs: float = 5e-4  # ... and lower by at least this (length units)

    def __post_init__(self):
        checks = {"steps": self.steps >= 1, "learning_rate": self.learning_rate > 0,
                  "final_lr_fraction": 0 <= self.final_lr_fraction <= 1, "num_plan_points": self.num_plan_points >= 2,
                  "assign_every": self.assign_every >= 1 and self.steps % self.assign_every == 0,
                  "span_margin": self.span_margin >= 0, "min_motion": self.min_motion >= 0,
                  "switch_to_prismatic": 0 < self.switch_to_prismatic <= 1,
                  "switch_to_revolute": 0 < self.switch_to_revolute <= 1, "switch_abs": self.switch_abs >= 0,
                  "max_radius_factor": self.max_radius_factor > 0, "batch_chunk": self.batch_chunk >= 0,
                  "prior_axis_weight": self.prior_axis_weight >= 0, "prior_axis_scale": self.prior_axis_scale > 0,
                  "prior_origin_weight": self.prior_origin_weight >= 0,
                  "prior_origin_scale": self.prior_origin_scale > 0, "prior_type_cost": self.prior_type_cost >= 0,
                  "holdout_fraction": 0 <= self.holdout_fraction < 1,
                  "prior_reference_points": self.prior_reference_points >= 0, "accept_ratio": 0 < self.accept_ratio <= 1,
                  "accept_abs": self.accept_abs >= 0}
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"RefitConfig.{name} = {getattr(self, name)!r} is invalid"
                                 + (" (steps must be a multiple of assign_every)" if name == "assign_every" else ""))

    @property
    def has_prior(self) -> bool:
        return self.prior_axis_weight > 0 or self.prior_origin_weight > 0 or self.prior_type_cost > 0

    @classmethod
    def paper(cls, **overrides) -> "RefitConfig":
        """The paper's loss alone: no MAP prior, no held-out acceptance."""
        return cls(**{"prior_axis_weight": 0.0, "prior_origin_weight": 0.0, "prior_type_cost": 0.0,
                      "holdout_fraction": 0.0, **overrides})

    @classmethod
    def cpu(cls) -> "RefitConfig":
        """The 2-core CPU preset: the defaults (400 steps, the Hungarian every 10th, L = 128 so H <= 106), batches
        vmapped 8 trials at a time (chunked against whole-batch timings on the 2-core CPU:
        experiments/results/bench_refit_cpu/bench_refit.md and bench_refit_chunk0.md)."""
        return cls(batch_chunk=8)

    @classmethod
    def gpu(cls) -> "RefitConfig":
        """The accelerator preset: 500 steps, the Hungarian every 5th, L = 160 (trial buffers up to H = 133)."""
        return cls(steps=500, num_plan_points=160, assign_every=5)


def _valid_mask(actual_points: jax.Array, valid) -> jax.Array:
    return jnp.ones(actual_points.shape[:-1], bool) if valid is None else jnp.asarray(valid, bool)


def _planned_points(joint: JointEstimate, start: jax.Array, displacements: jax.Array) -> jax.Array:
    return joint_trajectory(joint.joint_type, start[None], joint.axis, joint.origin, displacements)[:, 0]


def refit_plan_points(joint: JointEstimate, start: jax.Array, actual_points: jax.Array, valid: jax.Array,
                      num_points: int, span_margin: float) -> tuple[jax.Array, jax.Array]:
    """P_plan(psi): (planned points (L, 3), their displacements (L,)) of the start's path under psi, covering the
    valid actual points' displacement range (and 0) widened by `span_margin` of its width at each end."""
    progress = jax.lax.stop_gradient(joint_progress(joint, start, actual_points))
    low = jnp.minimum(0.0, jnp.min(jnp.where(valid, progress, jnp.inf)))
    high = jnp.maximum(0.0, jnp.max(jnp.where(valid, progress, -jnp.inf)))
    low, high = jnp.where(jnp.any(valid), low, 0.0), jnp.where(jnp.any(valid), high, 0.0)
    width = high - low
    displacements = jnp.linspace(low - span_margin * width, high + span_margin * width, num_points)
    return _planned_points(joint, start, displacements), displacements


def _pair_loss(actual_points: jax.Array, matched_planned: jax.Array, valid: jax.Array) -> jax.Array:
    """Mean over valid rows of |actual_h - planned_{C(h)}|."""
    distances = safe_norm(actual_points - matched_planned)
    return jnp.sum(jnp.where(valid, distances, 0.0)) / jnp.maximum(jnp.sum(valid), 1)


def matched_loss(actual_points: jax.Array, planned_points: jax.Array, valid: jax.Array | None = None
                 ) -> tuple[jax.Array, jax.Array]:
    """(loss, cols): the paper's `1/H sum C[h, l] |a_h - p_l|` with C the Hungarian assignment, and the planned
    index matched to each actual point (H,). Invalid rows cost 0 against every column (they take leftovers and
    do not count). Needs L >= H. Differentiable in the points with the assignment held fixed."""
    num_actual, num_planned = actual_points.shape[-2], planned_points.shape[-2]
    if num_planned < num_actual:
        raise ValueError(f"matched_loss needs at least as many planned points as actual ones (one-to-one), got "
                         f"L={num_planned} planned for H={num_actual} actual")
    valid = _valid_mask(actual_points, valid)
    distances = safe_norm(actual_points[:, None, :] - planned_points[None, :, :])
    cost = jnp.nan_to_num(jax.lax.stop_gradient(jnp.where(valid[:, None], distances, 0.0)), nan=1e6, posinf=1e6)
    _, cols = assignment.solve(cost)  # rows are 0..H-1 in order (H <= L)
    return _pair_loss(actual_points, planned_points[cols], valid), cols


def refit_loss(joint: JointEstimate, start_point: jax.Array, actual_points: jax.Array, valid: jax.Array | None = None,
               config: RefitConfig = RefitConfig()) -> jax.Array:
    """The refit's loss at psi: P_plan(psi) from `start_point`, the assignment recomputed for it."""
    valid = _valid_mask(actual_points, valid)
    planned, _ = refit_plan_points(joint, start_point, actual_points, valid, config.num_plan_points,
                                   config.span_margin)
    return matched_loss(actual_points, planned, valid)[0]


def _retract(params: dict) -> dict:
    """The axis back on the unit sphere and the origin at the start's foot on the axis (the centre of the start's
    circle): a tilt of the axis then turns the circle about its own centre, not about a far point, which
    decouples the axis from the origin for the optimiser. Any point on the axis is an origin."""
    axis = safe_normalize(params["axis"])
    origin = params["origin"] + jnp.sum((params["start"] - params["origin"]) * axis) * axis
    return {**params, "axis": axis, "origin": origin}





def _fit(joint: JointEstimate, start: jax.Array, actual: jax.Array, valid: jax.Array, config: RefitConfig,
         prior: JointEstimate, prior_scale: jax.Array | float = 1.0):
    """Adam over (axis, origin, start) from `joint` on the paper's loss (+ the MAP prior's term toward `prior`
    when `config.has_prior`, times `prior_scale`: 0 fits the data alone): (fitted joint, fitted start, final paper
    loss, loss per step)."""
    schedule = optax.cosine_decay_schedule(config.learning_rate, config.steps, alpha=config.final_lr_fraction)
    optimizer = optax.adam(schedule, b2=config.adam_b2)
    params = _retract({"axis": joint.axis, "origin": joint.origin, "start": start})
    strength = prior_strength(valid, config) * prior_scale

    def joint_of(p):
        return JointEstimate(joint_type=joint.joint_type, axis=p["axis"], origin=p["origin"])

    def loss_at(p, matched_displacements):
        loss = _pair_loss(actual, _planned_points(joint_of(p), p["start"], matched_displacements), valid)
        if config.has_prior:  # static: weight 0 is the paper's loss exactly
            loss = loss + strength * prior_penalty(joint_of(p), p["start"], prior, config)
        return loss

    def step(carry, _, cell_centres, half_cell):
        p, state = carry
        matched = cell_centres
        if config.refine_within_cell:  # the nearest point of the matched cell, from the current psi
            progress = joint_progress(joint_of(p), p["start"], actual)
            matched = jnp.clip(progress, cell_centres - half_cell, cell_centres + half_cell)
        loss, grads = jax.value_and_grad(loss_at)(p, jax.lax.stop_gradient(matched))
        updates, state = optimizer.update(grads, state, p)
        return (_retract(optax.apply_updates(p, updates)), state), loss

    def reassign(carry, _):
        p = carry[0]
        planned, displacements = refit_plan_points(joint_of(p), p["start"], actual, valid, config.num_plan_points,
                                                   config.span_margin)
        _, cols = matched_loss(actual, jax.lax.stop_gradient(planned), valid)
        half_cell = 0.5 * (displacements[1] - displacements[0])
        inner = functools.partial(step, cell_centres=displacements[cols], half_cell=half_cell)
        return jax.lax.scan(inner, carry, None, length=config.assign_every)

    (params, _), history = jax.lax.scan(reassign, (params, optimizer.init(params)), None,
                                        length=config.steps // config.assign_every)
    fitted = joint_of(params)
    final = refit_loss(fitted, params["start"], actual, valid, config)
    return fitted, params["start"], final, history.reshape(-1)


def _other_type_start(prior: JointEstimate, start: jax.Array, actual: jax.Array, valid: jax.Array,
                      config: RefitConfig, same_type: bool = False) -> tuple[JointEstimate, jax.Array]:
    """(initial psi of the other moving type, or of the prior's own with `same_type`, from the data; whether it is
    usable)."""
    offsets = safe_norm(actual - start)
    far_dist = jnp.where(valid, offsets, -1.0)
    far = actual[jnp.argmax(far_dist)]
    middle = actual[jnp.argmin(jnp.where(valid, jnp.abs(offsets - 0.5 * jnp.max(far_dist)), jnp.inf))]
    chord = far - start
    chord_length = safe_norm(chord)
    slide_axis = safe_normalize(chord)
    # Circumcircle of (start, middle, far): centre = a + (|ac|^2 n x ab + |ab|^2 ac x n) / (2 |n|^2).
    ab, ac = middle - start, chord
    normal = jnp.cross(ab, ac)
    normal_sq = jnp.sum(normal * normal)
    circle_ok = normal_sq > 1e-12 * jnp.maximum(chord_length, 1e-9) ** 4
    centre = start + (jnp.sum(ac * ac) * jnp.cross(normal, ab) + jnp.sum(ab * ab) * jnp.cross(ac, normal)) / (
        2.0 * jnp.where(circle_ok, normal_sq, 1.0))
    circle_ok = circle_ok & (safe_norm(centre - start) <= config.max_radius_factor * chord_length)
    hinge_axis = safe_normalize(normal)
    other_type = jnp.where(prior.joint_type == JointType.REVOLUTE, JointType.PRISMATIC, JointType.REVOLUTE)
    other_type = prior.joint_type if same_type else other_type
    revolute = other_type == JointType.REVOLUTE
    axis = jnp.where(revolute, hinge_axis, slide_axis)
    origin = jnp.where(revolute & circle_ok, centre, start)
    # Both initial axes give the farthest point a positive displacement: flip to the prior's sign.
    prior_sign = jnp.sign(joint_progress(prior, start, far))
    axis = jnp.where(prior_sign < 0, -axis, axis)
    usable = jnp.where(revolute, circle_ok, chord_length > 0.0)
    axis = jnp.where(usable, axis, prior.axis)
    return JointEstimate(joint_type=other_type.astype(jnp.int32), axis=axis, origin=origin), usable


def _select(flag, a, b):
    return jax.tree.map(lambda x, y: jnp.where(flag, x, y), a, b)



def refit(joint: JointEstimate, start_point: jax.Array, actual_points: jax.Array, valid: jax.Array | None = None,
          config: RefitConfig = RefitConfig(), prior: JointEstimate | None = None) -> RefitResult:
    """Refit psi to the recorded grasp-point positions `actual_points` (H, 3) of a motion that began at
    `start_point` (3,); `valid` (H,) marks the recorded entries of a padded buffer (default: all). The fits start
    from `joint`; the MAP prior (when `config.has_prior`) pulls toward `prior` (default: `joint`), e.g. the
    network's first estimate while `joint` is the latest refit.

    Jit it with `config` static (`refit_jit`), or use `refit_batch` for a batch. See the module docstring.
    """
    actual_points = jnp.asarray(actual_points, jnp.float32)
    needed = (1.0 + 2.0 * config.span_margin) * actual_points.shape[-2]
    if actual_points.ndim != 2 or actual_points.shape[-1] != 3:
        raise ValueError(f"refit: actual_points must have shape (H, 3), got {actual_points.shape}")
    if config.num_plan_points < needed:
        raise ValueError(f"refit: RefitConfig.num_plan_points = {config.num_plan_points} is too few for "
                         f"H = {actual_points.shape[-2]} actual points: need >= (1 + 2 span_margin) H = {needed:.0f}")
    start_point = jnp.asarray(start_point, jnp.float32)
    valid = _valid_mask(actual_points, valid)

    def as_estimate(j, unit=True):
        axis = jnp.asarray(j.axis, jnp.float32)
        return JointEstimate(joint_type=jnp.asarray(j.joint_type, jnp.int32), origin=jnp.asarray(j.origin, jnp.float32),
                             axis=safe_normalize(axis) if unit else axis)

    given, init = as_estimate(joint, unit=False), as_estimate(joint)
    anchor = init if prior is None else as_estimate(prior)
    moving_type = (init.joint_type == JointType.REVOLUTE) | (init.joint_type == JointType.PRISMATIC)
    farthest = jnp.max(jnp.where(valid, safe_norm(actual_points - start_point), 0.0))
    moved = moving_type & jnp.any(valid) & (farthest > config.min_motion)

    strength = prior_strength(valid, config)

    def objective(fit, fit_start, loss):
        return loss + strength * prior_penalty(fit, fit_start, anchor, config) if config.has_prior else loss

    initial_loss = refit_loss(init, start_point, actual_points, valid, config)
    # The fits from the given psi, from the data's own circle or line of the given type (the bounded prior's
    # objective is not convex; fitted to the data alone) and of the other type run as one vmapped fit: one copy of
    # the fit in the program and a third of the sequential depth on an accelerator (the same results; on the 2-core
    # CPU ~8 % less compile and the same run time in a one-off timing, session 18; the accelerator is unmeasured).
    starts = {"given": (init, jnp.asarray(True), 1.0)}
    if config.has_prior and config.prior_free_start:
        starts["free"] = (*_other_type_start(init, start_point, actual_points, valid, config, same_type=True), 0.0)
    if config.redecide_type:
        starts["other"] = (*_other_type_start(init, start_point, actual_points, valid, config), 1.0)
    inits = jax.tree.map(lambda *leaves: jnp.stack(leaves), *[s[0] for s in starts.values()])
    scales = jnp.asarray([s[2] for s in starts.values()], jnp.float32)
    fits = jax.vmap(lambda j, scale: _fit(j, start_point, actual_points, valid, config, anchor, scale))(inits, scales)
    fit_of = {name: jax.tree.map(lambda leaf, i=i: leaf[i], fits) for i, name in enumerate(starts)}
    fitted, fitted_start, loss, history = fit_of["given"]
    if "free" in fit_of:  # keep the lower objective
        free, usable = fit_of["free"], starts["free"][1]
        better = usable & (objective(*free[:3]) < objective(fitted, fitted_start, loss))
        fitted, fitted_start, loss = jax.tree.map(lambda a, b: jnp.where(better, a, b), free[:3],
                                                  (fitted, fitted_start, loss))
    loss_other = jnp.asarray(jnp.inf, loss.dtype)
    switched = jnp.asarray(False)
    if config.redecide_type:
        (other, other_start, other_loss, _), usable = fit_of["other"], starts["other"][1]
        loss_other = jnp.where(usable, other_loss, jnp.inf)
        ratio = jnp.where(other.joint_type == JointType.PRISMATIC, config.switch_to_prismatic,
                          config.switch_to_revolute)
        switched = usable & (loss_other < ratio * loss) & (loss - loss_other >= config.switch_abs)
        if config.has_prior:  # and better with the prior's terms too (a type change costs prior_type_cost)
            switched = switched & (objective(other, other_start, other_loss) < objective(fitted, fitted_start, loss))
        # Prismatic motion ignores the origin: a switch to prismatic puts it on the grasp point's fitted line.
        other = other.replace(origin=jnp.where(other.joint_type == JointType.PRISMATIC, other_start, other.origin))
        fitted = _select(switched, other, fitted)
        fitted_start = jnp.where(switched, other_start, fitted_start)
    # The origin does not enter a prismatic fit: keep the given one when the type stays prismatic.
    keep_origin = (fitted.joint_type == JointType.PRISMATIC) & ~switched
    fitted = fitted.replace(origin=jnp.where(keep_origin, init.origin, fitted.origin))
    kept_loss = jnp.where(switched, loss_other, loss)

    accepted = jnp.asarray(True)
    if config.holdout_fraction > 0:  # the same fit on the earlier points must predict the latest ones better
        early, held = holdout_masks(valid, config.holdout_fraction)
        early_init = init
        if config.redecide_type:
            early_init = _select(switched, _other_type_start(init, start_point, actual_points, early, config)[0], init)
        early_fit = _fit(early_init, start_point, actual_points, early, config, anchor)[0]
        residual_fit = path_residual(early_fit, start_point, actual_points, held)
        residual_given = path_residual(init, start_point, actual_points, held)
        accepted = ((residual_fit < config.accept_ratio * residual_given)
                    & (residual_given - residual_fit >= config.accept_abs))
    take = moved & accepted
    chosen = _select(take, fitted, given)  # not moved or not accepted: psi as given
    return RefitResult(joint=chosen, start=jnp.where(take, fitted_start, start_point),
                       loss=jnp.where(take, kept_loss, initial_loss), initial_loss=initial_loss,
                       loss_prior_type=jnp.where(moved, loss, initial_loss),
                       loss_other_type=jnp.where(moved, loss_other, jnp.inf), switched=take & switched,
                       moved=moved, accepted=take, loss_history=history)


refit_jit = jax.jit(refit, static_argnames=("config",))


@functools.partial(jax.jit, static_argnames=("config",))
def refit_batch(joints: JointEstimate, start_points: jax.Array, actual_points: jax.Array,
                valid: jax.Array | None = None, config: RefitConfig = RefitConfig(),
                priors: JointEstimate | None = None) -> RefitResult:
    """`refit` vmapped over a batch of trials (every field with a leading batch axis B), jitted; `priors` the
    MAP prior's psi per trial (default: `joints`).

    `config.batch_chunk = k > 0` runs k trials at a time instead (`lax.map`): the Hungarian solver's while loop runs
    as long as its slowest trial, and a CPU gains nothing from wide vectors, so small chunks are faster there. A
    batch that is not a multiple of k is padded with its last trial (the results sliced off): `lax.map` would
    compile a second program for the remainder, doubling the compile (18 s against 9 s for 12 trials in chunks
    of 8 on the 2-core CPU: a one-off timing in session 18, not a committed benchmark).
    """
    if valid is None:
        valid = jnp.ones(actual_points.shape[:-1], bool)
    if priors is None:
        priors = joints
    one = functools.partial(refit, config=config)
    trials = (joints, start_points, actual_points, valid, priors)
    if config.batch_chunk:
        count = actual_points.shape[0]
        chunk = min(config.batch_chunk, count)
        pad = -count % chunk
        if pad:
            trials = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]), trials)
        out = jax.lax.map(lambda trial: one(*trial[:4], prior=trial[4]), trials, batch_size=chunk)
        return jax.tree.map(lambda x: x[:count], out) if pad else out
    return jax.vmap(lambda j, s, a, v, p: one(j, s, a, v, prior=p))(*trials)
