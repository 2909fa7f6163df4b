"""Joint kinematics in JAX: rotations, joint trajectories, axis projections, and joint-error metrics.

Every later stage uses these functions: the network's regression targets (`point_to_axis_projection`), the
manipulation planner (`joint_trajectory`), the refit by gradient descent (differentiable in axis and origin), and
the evaluation (`axis_angle_error_deg`, `line_distance`). All are pure, `jax.jit`-compiled, and work under
`jax.vmap` and `jax.grad`.

Conventions
-----------
- Units are metres and radians. A joint is an axis direction `axis` (any non-zero length; it is normalised here)
  through a point `origin`. A revolute joint moves a point p to `R(u, theta) (p - q) + q` (Rodrigues, right-hand
  rule about u); a prismatic joint moves it to `p + delta u`. The paper's eq. 3 omits the `- q`: that is a typo.
- Joint type codes are `gamma_jax.types.JointType` (STATIC 0, REVOLUTE 1, PRISMATIC 2, the segmentation classes).
- Vectors live on the last axis (size 3); the error metrics broadcast over leading axes. Float inputs keep their
  dtype (float32 by default, float64 under `jax.enable_x64`); integer inputs become the default float dtype.

Degenerate inputs (never NaN, neither in the values nor in the gradients)
-------------------------------------------------------------------------
A vector whose norm is at most `eps` (default 1e-9) counts as zero. Square roots and divisions use the
"double where" trick, so the gradient at a degenerate input is finite (zero through the degenerate part).
- `safe_normalize(0) = 0` and `safe_norm(0) = 0`.
- Zero axis: `rodrigues` gives the identity, `revolute_trajectory` and `prismatic_trajectory` leave the points where
  they are, and `point_to_axis_projection` treats the axis as the single point `origin` (returns `origin - p`).
- Unknown joint type code in `joint_trajectory`: treated as STATIC (points do not move).
- Axis errors: a zero vector counts as orthogonal to everything, so the error is 90 deg (folded and unfolded).
- `line_distance`: parallel (or identical) lines give the point-to-line distance (0 for identical lines); a zero
  direction makes that line a single point, giving the point-to-line distance (point-to-point if both are zero).
  The distance is genuinely discontinuous at parallel lines (nearly parallel lines may cross far away).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from gamma_jax.types import JointType

__all__ = [
    "DEFAULT_EPS",
    "safe_norm",
    "safe_normalize",
    "rodrigues",
    "revolute_trajectory",
    "prismatic_trajectory",
    "joint_trajectory",
    "axis_angle_error_deg",
    "axis_angle_error_unfolded_deg",
    "line_distance",
    "point_to_axis_projection",
]

# Norms at or below this count as zero (a "no direction" vector).
DEFAULT_EPS = 1e-9
# Lines whose directions make an angle with sine at or below this count as parallel.
DEFAULT_PARALLEL_TOL = 1e-6


def _as_float(x: jax.Array) -> jax.Array:
    """The array as a float array: float dtypes kept, others cast to the default float dtype."""
    x = jnp.asarray(x)
    if jnp.issubdtype(x.dtype, jnp.floating):
        return x
    return x.astype(jnp.result_type(float))


def _safe_sqrt(x: jax.Array, ok: jax.Array) -> jax.Array:
    """sqrt(x) where `ok`, else 0, with a finite (zero) gradient where not `ok`."""
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1.0)), 0.0)


@jax.jit
def safe_norm(v: jax.Array, eps: float = DEFAULT_EPS) -> jax.Array:
    """Euclidean norm over the last axis; 0 (with zero gradient) where the norm is at most `eps`."""
    v = _as_float(v)
    squared = jnp.sum(v * v, axis=-1)
    return _safe_sqrt(squared, squared > eps * eps)


@jax.jit
def safe_normalize(v: jax.Array, eps: float = DEFAULT_EPS) -> jax.Array:
    """`v / |v|` over the last axis; the zero vector (with zero gradient) where `|v| <= eps`."""
    v = _as_float(v)
    squared = jnp.sum(v * v, axis=-1, keepdims=True)
    ok = squared > eps * eps
    inv_norm = jnp.where(ok, jax.lax.rsqrt(jnp.where(ok, squared, 1.0)), 0.0)
    return v * inv_norm


def _skew(u: jax.Array) -> jax.Array:
    """Cross-product matrix K with K @ x = u x x, for u of shape (3,)."""
    zero = jnp.zeros_like(u[0])
    return jnp.array(
        [
            [zero, -u[2], u[1]],
            [u[2], zero, -u[0]],
            [-u[1], u[0], zero],
        ]
    )


@jax.jit
def rodrigues(axis: jax.Array, angle: jax.Array) -> jax.Array:
    """Rotation matrix by `angle` (radians, right hand) about `axis` (3,), normalised here.

    `angle` may have any shape S; the result has shape S + (3, 3). A zero axis gives the identity.
    """
    u = safe_normalize(_as_float(axis))
    angle = _as_float(angle)
    dtype = jnp.result_type(u, angle)
    u, angle = u.astype(dtype), angle.astype(dtype)
    k = _skew(u)
    k2 = k @ k
    sin = jnp.sin(angle)[..., None, None]
    one_minus_cos = 2.0 * jnp.square(jnp.sin(0.5 * angle))[..., None, None]  # accurate for small angles
    return jnp.eye(3, dtype=dtype) + sin * k + one_minus_cos * k2


@jax.jit
def revolute_trajectory(points: jax.Array, axis: jax.Array, origin: jax.Array, angles: jax.Array) -> jax.Array:
    """Points (N, 3) rotated about the line (axis, origin) by each angle: `R(u, theta)(p - q) + q`.

    `angles` of shape S (usually (T,)) gives shape S + (N, 3). A zero axis leaves the points in place.
    """
    points, origin = _as_float(points), _as_float(origin)
    rotations = rodrigues(axis, angles)
    relative = points - origin
    return jnp.einsum("...ij,nj->...ni", rotations, relative) + origin


@jax.jit
def prismatic_trajectory(points: jax.Array, axis: jax.Array, distances: jax.Array) -> jax.Array:
    """Points (N, 3) slid along the normalised axis by each distance: `p + delta u`.

    `distances` of shape S (usually (T,)) gives shape S + (N, 3). A zero axis leaves the points in place.
    """
    points, distances = _as_float(points), _as_float(distances)
    u = safe_normalize(_as_float(axis))
    return points + distances[..., None, None] * u


@jax.jit
def joint_trajectory(
    joint_type: jax.Array, points: jax.Array, axis: jax.Array, origin: jax.Array, values: jax.Array
) -> jax.Array:
    """Points (N, 3) moved by a joint of code `joint_type` (REVOLUTE=1, PRISMATIC=2, else static) to each value.

    Dispatches with `jnp.where`, not Python branching, so it vmaps over batches that mix joint types. `values` are
    angles (radians) for revolute joints and distances for prismatic ones (where `origin` is ignored); shape S gives
    S + (N, 3). Any other code (STATIC = 0 included) repeats the points unchanged.
    """
    joint_type = jnp.asarray(joint_type)
    revolute = revolute_trajectory(points, axis, origin, values)
    prismatic = prismatic_trajectory(points, axis, values)
    static = jnp.broadcast_to(_as_float(points), revolute.shape).astype(revolute.dtype)
    moved = jnp.where(joint_type == int(JointType.PRISMATIC), prismatic.astype(revolute.dtype), static)
    return jnp.where(joint_type == int(JointType.REVOLUTE), revolute, moved)


def _angle_between_deg(pred: jax.Array, true: jax.Array, fold: bool, eps: float) -> jax.Array:
    """Angle in degrees between vectors (last axis); folded uses |cos|. Zero vectors give 90."""
    pred, true = _as_float(pred), _as_float(true)
    pred, true = jnp.broadcast_arrays(pred, true)
    u_pred, u_true = safe_normalize(pred, eps), safe_normalize(true, eps)
    degenerate = (safe_norm(pred, eps) == 0.0) | (safe_norm(true, eps) == 0.0)
    cosine = jnp.sum(u_pred * u_true, axis=-1)
    if fold:
        cosine = jnp.abs(cosine)
    # atan2(|a x b|, a . b) is accurate near 0 and 180 deg where arccos is not, and its gradient stays finite.
    sine = safe_norm(jnp.cross(u_pred, u_true), eps)
    # Double where: at a degenerate pair atan2 would see (0, 0), whose gradient is NaN.
    sine = jnp.where(degenerate, 1.0, sine)
    cosine = jnp.where(degenerate, 0.0, cosine)
    return jnp.degrees(jnp.arctan2(sine, cosine))


@jax.jit
def axis_angle_error_deg(pred: jax.Array, true: jax.Array, eps: float = DEFAULT_EPS) -> jax.Array:
    """Sign-agnostic angle (deg, in [0, 90]) between axes `pred` and `true` (..., 3), as the GAMMA paper reports.

    `u` and `-u` give 0. A zero vector gives 90.
    """
    return _angle_between_deg(pred, true, fold=True, eps=eps)


@jax.jit
def axis_angle_error_unfolded_deg(pred: jax.Array, true: jax.Array, eps: float = DEFAULT_EPS) -> jax.Array:
    """Oriented angle (deg, in [0, 180]) between axes `pred` and `true` (..., 3): `u` and `-u` give 180.

    A zero vector gives 90.
    """
    return _angle_between_deg(pred, true, fold=False, eps=eps)


@jax.jit
def line_distance(
    p1: jax.Array,
    d1: jax.Array,
    p2: jax.Array,
    d2: jax.Array,
    eps: float = DEFAULT_EPS,
    parallel_tol: float = DEFAULT_PARALLEL_TOL,
) -> jax.Array:
    """Shortest distance between the line through p1 along d1 and the line through p2 along d2 (all (..., 3)).

    Skew lines: `|(p2 - p1) . n| / |n|` with `n = d1 x d2`. Parallel lines (sine of their angle at most
    `parallel_tol`), identical lines included: the distance from p2 to line 1. A zero direction makes that line the
    single point p; two zero directions give `|p2 - p1|`. This is the GAMMA/ANCSH origin error.
    """
    p1, d1, p2, d2 = (_as_float(x) for x in (p1, d1, p2, d2))
    p1, d1, p2, d2 = jnp.broadcast_arrays(p1, d1, p2, d2)
    u1, u2 = safe_normalize(d1, eps), safe_normalize(d2, eps)
    offset = p2 - p1
    normal = jnp.cross(u1, u2)
    sine = safe_norm(normal, eps)
    skew = sine > parallel_tol  # False also when either direction is zero (its unit vector is 0)
    u_normal = normal / jnp.where(skew, sine, 1.0)[..., None]
    skew_distance = jnp.abs(jnp.sum(offset * u_normal, axis=-1))
    # Parallel or degenerate: the offset's component perpendicular to whichever direction exists (none: all of it).
    line1_exists = safe_norm(d1, eps) > 0.0
    u_ref = jnp.where(line1_exists[..., None], u1, u2)
    perpendicular = offset - jnp.sum(offset * u_ref, axis=-1, keepdims=True) * u_ref
    parallel_distance = safe_norm(perpendicular, eps)
    return jnp.where(skew, skew_distance, parallel_distance)


@jax.jit
def point_to_axis_projection(points: jax.Array, axis: jax.Array, origin: jax.Array) -> jax.Array:
    """Vector (N, 3) from each point to its foot on the axis line (axis, origin): `p + v` lies on the line.

    `v = (q - p) - ((q - p) . u) u`, perpendicular to u: GAMMA's projection regression target. A zero axis reduces
    the line to the point `origin`, so `v = origin - p`.
    """
    points, origin = _as_float(points), _as_float(origin)
    u = safe_normalize(_as_float(axis))
    to_origin = origin - points
    return to_origin - jnp.sum(to_origin * u, axis=-1, keepdims=True) * u
