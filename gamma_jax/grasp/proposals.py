"""Grasp and push proposals on a partial point cloud: an antipodal sampler with an occlusion-aware far contact.

Grasps. A seed point p0 of the part (the seen contact, outward normal n0) gets a closing axis x drawn in the friction
cone around -n0 (half-angle atan(mu)), an approach axis z perpendicular to x (the view ray through p0 projected off x,
turned about x by up to `approach_spread`: the hand comes from the camera side) and a depth (fingertips past the
closing line). The far contact is the farthest part point along x inside the pads' band (pad width across y, finger
length along z) within the opening: the first point the far pad touches. A pose is valid when
- the width (along x, p0 -> far contact) lies in [min_width, max_opening - 2 clearance];
- the pads close on the part only: every cloud point between the open fingers, inside the pads' band, is a point of
  the part within [-clearance, width + clearance] along x (p0 is the first contact, nothing else is squeezed);
- no cloud point (whole cloud, every part) lies in the two finger boxes or the palm box of the fully open hand, grown
  by `collision_margin` and swept back along -z by `approach_sweep` (`gamma_jax.grasp.hand`);
- with `max_palm_occlusion` < 1, at most that fraction of the swept palm lies behind seen surfaces, where hidden
  parts may be (`gamma_jax.grasp.visibility`).
Single views. Every visible normal faces the camera, so on a convex part no two seen surfaces have opposed normals
(measured: no pair within mu = 0.5 among 20 parts of rendered cabinets). The far contact is then the part's silhouette
seen from the hand, the hidden far side assumed to end there (the hand opens wider by `clearance`); `alignment[:, 1]`
says how well the far patch faces +x. `strict_antipodal=True` keeps only poses antipodal at both contacts (complete or
fused clouds, or outward normals given by the caller): the classic two-sided friction-cone test.
Sampling. Seeds are drawn in proportion to the surface variation (`max(variation, seed_floor)`): handles and edges,
where grasps exist, outweigh flat panels (3x the valid grasps of uniform seeds on rendered cabinets). Each of
`grasp_candidates` poses is screened against `screen_points` random cloud points by tests that hold whatever the
width (a point in the palm box, or of another part between the pads, for every width): a certain rejection, so no
valid pose is lost; up to `grasp_screened` survivors get the exact test on the whole cloud. On 16 parts of rendered
cabinets (10000 points) 8192 candidates -> 1024 screened give 2557 valid grasps against 4082 for the exact test on
all 8192 (every valid grasp on the parts that have fewer than ~150), and 2072 for a screen by the full test on the
subset (it loses the rare ones: its width comes from a subsample).
Pushes. The closed hand's fingertips on a part point, approaching along the inward normal -n, the closing axis spun
at random about it; valid when the closed hand standing `push_standoff` back (and its sweep) holds no cloud point.
A `back_push_fraction` of them approach along +n instead: from behind the visible surface, onto the part's hidden
face a panel's thickness behind the point (a camera that sees the inside of an open door sees only the face that
pushing would open further; closing it needs the other face). Their sweep lies behind the surface, checked the same.
With `push_edge_radius` > 0 a push contact must also lie inside its part's seen surface, not at an edge (the
part's points around it in its tangent plane centred on it).
Speed (`experiments/bench_proposals.py --config cpu`: valid grasps and pushes per part, CPU and wall seconds, the
per-cloud checks and normals, the one-off compile per preset and point bucket): `experiments/results/proposals_cpu.md`
and the `.json` beside it.
Batches of clouds (one sampler program for many trials): `gamma_jax.grasp.batch`.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from gamma_jax.grasp.hand import hand_coordinates, inside_hand, orthonormal, unit
from gamma_jax.grasp.normals import CloudError, check_points, estimate_normals
from gamma_jax.grasp.types import ProposalKind, Proposals, concatenate
from gamma_jax.grasp.visibility import palm_occlusion


class ProposalError(ValueError):
    """Proposals cannot be sampled from these inputs (empty part, mismatched shapes); names the input."""


@dataclasses.dataclass(frozen=True)
class ProposalConfig:
    """A Franka hand (lengths in the cloud's units: metres, or PartNet-Mobility's, where the peers' hand is real size)
    and the sampler's budget. Frames as in `gamma_jax.grasp.types`: x closing, y lateral, z approach."""

    max_opening: float = 0.08  # between the pads' inner faces, fully open
    finger_length: float = 0.054  # along z, palm face to fingertip
    finger_thickness: float = 0.012  # along x
    pad_width: float = 0.02  # along y
    palm_width: float = 0.2  # along x
    palm_depth: float = 0.063  # along y
    palm_height: float = 0.058  # along z, behind the fingers
    friction: float = 0.5  # mu: cone half-angle atan(mu) for the closing axis (and the strict far-contact test)
    num_grasps: int = 256  # grasp proposals returned (valid first, then invalid padding)
    grasp_candidates: int = 8192  # sampled poses, screened against `screen_points` random cloud points ...
    grasp_screened: int = 1024  # ... of which this many survivors get the exact test on the whole cloud
    screen_points: int = 2048
    num_pushes: int = 64
    push_candidates: int = 256
    strict_antipodal: bool = False
    approach_spread: float = math.radians(60.0)  # max turn of the approach about x away from the view ray
    min_width: float = 0.005
    depth_range: tuple[float, float] = (0.009, 0.035)  # fingertips this far past the closing line (uniform); 0.009:
    #                                                     the closing line at sim/gripper's TCP
    clearance: float = 0.003  # contact tolerance along x (sensor noise), extra opening past the far contact
    collision_margin: float = 0.002
    approach_sweep: float = 0.15  # hand travel from the pre-grasp, swept by the collision boxes
    max_palm_occlusion: float = 0.2  # grasps whose swept palm lies more than this fraction behind seen surfaces
    #                                  are invalid (`grasp.visibility`; 1.0: no such test). On validation labels
    #                                  (experiments/results/free_space) those succeed 17 % of the time, the rest 77 %
    free_space_bin: float = 0.005  # ray-bin size of the range image (~3 pixels of the cpu render)
    free_space_tolerance: float = 0.02  # a palm sample this far behind its bin's nearest seen depth is occluded
    push_standoff: float = 0.005
    back_push_fraction: float = 0.5  # of push candidates approaching the surface's hidden side (along +n; see below)
    # Edge test of push contacts (0: off): the part's points within this radius of the contact in its tangent plane
    # (and within half of it off the plane) must number `push_support_points` and be centred on it, their mean
    # offset under `push_edge_shift` x the radius. Fingertips pushing within ~1 cm of a panel's edge slide off it
    # while the hand moves on (session 12's validation traces). A half-disc's centroid lies 0.42 r off its centre;
    # 0.15 r rejects contacts within ~0.55 r of an edge.
    push_edge_radius: float = 0.0
    push_edge_shift: float = 0.15
    push_support_points: int = 8
    seed_floor: float = 0.002  # seed weight of flat points (surface variation is ~0 on planes, up to 1/3)
    normal_neighbours: int = 16
    # How `grasp.batch.propose_clouds` proposes for a batch of clouds. True (the gpu preset): one device program
    # for the whole batch, normals included (brute-force kNN, `grasp.normals.estimate_normals_device`), the batch
    # padded to a few sizes. False: cloud by cloud, normals from the host's cKDTree. On the 2-core CPU that is the
    # faster way: the vmapped sampler costs what the loop costs (50 against 53 ms a cloud of 7700 points, 20 clouds),
    # and padding 20 trials to 24 adds a fifth (one-off timing, session 19).
    device_batch: bool = False
    point_bucket: int = 2048  # clouds are padded to a multiple of this (fewer compiled programs)
    chunk: int = 128  # poses tested together (memory: chunk x points)

    def __post_init__(self):
        for name in ("max_opening", "finger_length", "finger_thickness", "pad_width", "palm_width", "palm_depth",
                     "palm_height", "friction", "min_width"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"ProposalConfig.{name} must be positive, got {value}")
        for name in ("clearance", "collision_margin", "approach_sweep", "push_standoff", "seed_floor",
                     "free_space_tolerance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"ProposalConfig.{name} must be >= 0, got {value}")
        for count, pool in (("num_grasps", "grasp_screened"), ("grasp_screened", "grasp_candidates"),
                            ("num_pushes", "push_candidates")):
            if not 0 <= getattr(self, count) <= getattr(self, pool):
                raise ValueError(f"ProposalConfig.{count} ({getattr(self, count)}) must lie in [0, {pool} = "
                                 f"{getattr(self, pool)}]")
        if not 0.0 <= self.max_palm_occlusion <= 1.0:
            raise ValueError(f"ProposalConfig.max_palm_occlusion must lie in [0, 1], got {self.max_palm_occlusion}")
        if not 0.0 < self.free_space_bin < 0.5:
            raise ValueError(f"ProposalConfig.free_space_bin must lie in (0, 0.5), got {self.free_space_bin}")
        if not 0.0 <= self.back_push_fraction <= 1.0:
            raise ValueError(f"ProposalConfig.back_push_fraction must lie in [0, 1], got {self.back_push_fraction}")
        if not (np.isfinite(self.push_edge_radius) and self.push_edge_radius >= 0 and 0 < self.push_edge_shift < 1
                and self.push_support_points >= 1):
            raise ValueError(f"ProposalConfig push edge test: push_edge_radius must be >= 0 (0: off), push_edge_shift "
                             f"in (0, 1), push_support_points >= 1; got {self.push_edge_radius}, "
                             f"{self.push_edge_shift}, {self.push_support_points}")
        if self.num_grasps + self.num_pushes == 0:
            raise ValueError("ProposalConfig asks for no proposals (num_grasps = num_pushes = 0)")
        if self.min_width >= self.max_width:
            raise ValueError(f"ProposalConfig.min_width ({self.min_width}) must be below max_opening - 2 clearance "
                             f"({self.max_width})")
        lo, hi = self.depth_range
        if not 0 <= lo <= hi <= self.finger_length:
            raise ValueError(f"ProposalConfig.depth_range must satisfy 0 <= lo <= hi <= finger_length "
                             f"({self.finger_length}), got {self.depth_range}")
        if not 0 <= self.approach_spread <= math.pi / 2:
            raise ValueError(f"ProposalConfig.approach_spread must lie in [0, pi/2], got {self.approach_spread}")
        for name in ("normal_neighbours", "point_bucket", "chunk", "screen_points"):
            if getattr(self, name) < (3 if name == "normal_neighbours" else 1):
                raise ValueError(f"ProposalConfig.{name} too small: {getattr(self, name)}")

    @property
    def max_width(self) -> float:
        """Widest graspable section: the opening less the clearance on both sides."""
        return self.max_opening - 2 * self.clearance

    @property
    def cone_cosine(self) -> float:
        return 1.0 / math.sqrt(1.0 + self.friction ** 2)

    @classmethod
    def cpu(cls) -> "ProposalConfig":
        return cls()

    @classmethod
    def for_gripper(cls, gripper, **overrides) -> "ProposalConfig":
        """The hand of a `gamma_jax.sim.gripper.GripperConfig` (read by attribute), other fields from `overrides`."""
        palm = tuple(gripper.palm_size)
        hand = dict(max_opening=2 * gripper.finger_travel, finger_length=gripper.finger_length,
                    finger_thickness=gripper.finger_thickness, pad_width=gripper.finger_width, palm_width=palm[0],
                    palm_depth=palm[1], palm_height=palm[2])
        return cls(**{**hand, **overrides})

    @classmethod
    def gpu(cls) -> "ProposalConfig":
        return cls(num_grasps=1024, grasp_candidates=32768, grasp_screened=4096, screen_points=4096, num_pushes=256,
                   push_candidates=1024, chunk=1024, device_batch=True)


@struct.dataclass
class SurfaceCloud:
    """A cloud ready for sampling, padded to a bucket: `valid` marks real points, `part` the part to propose on
    (replace it to propose on another part of the same cloud), `variation` the PCA surface variation (seed prior)."""

    points: jax.Array  # (N, 3)
    normals: jax.Array  # (N, 3) unit, outward (toward the viewpoint)
    variation: jax.Array  # (N,)
    valid: jax.Array  # (N,) bool
    part: jax.Array  # (N,) bool
    viewpoint: jax.Array  # (3,)


def _count(count: int, chunk: int) -> int:
    return max(chunk, -(-count // chunk) * chunk)


def _chunked(fn, chunk: int, *arrays):
    """`fn` over leading-axis chunks of `arrays` (length a multiple of `chunk`), results concatenated."""
    out = jax.lax.map(lambda xs: fn(*xs), tuple(a.reshape((-1, chunk) + a.shape[1:]) for a in arrays))
    return jax.tree_util.tree_map(lambda a: a.reshape((-1,) + a.shape[2:]), out)


def _sample_seeds(key, weights, count):
    """`count` indices drawn in proportion to `weights` (N,) by the inverse CDF (`jax.random.categorical` draws N
    Gumbels a draw: 20x slower here)."""
    cdf = jnp.cumsum(weights)
    pick = jax.random.uniform(key, (count,)) * cdf[-1]
    return jnp.minimum(jnp.searchsorted(cdf, pick, side="right"), weights.shape[0] - 1)


def _grasp_test(points, normals, valid, part, origin, frame, depth, config: ProposalConfig):
    """Width, far contact (index into `points`), far alignment and validity of C poses (origin at the seed)."""
    t, y, z = hand_coordinates(points, origin, frame)
    tip = depth[:, None]
    band = valid & (jnp.abs(y) <= config.pad_width / 2) & (z >= tip - config.finger_length) & (z <= tip)
    search = band & part & (t >= -config.clearance) & (t <= config.max_width)
    width = jnp.max(jnp.where(search, t, -jnp.inf), axis=1, keepdims=True)
    facing = jnp.einsum("nd,cd->cn", normals, frame[:, :, 0])
    patch = jnp.where(search & (t >= width - config.clearance), facing, -jnp.inf)
    x = t - width / 2  # about the grasp centre
    on_part = part & (t >= -config.clearance) & (t <= width + config.clearance)
    stray = jnp.any(band & (jnp.abs(x) < config.max_opening / 2) & ~on_part, axis=1)
    hit = jnp.any(valid & inside_hand(x, y, z, config.max_opening, tip, config.approach_sweep, config,
                                      config.collision_margin), axis=1)
    width = width[:, 0]
    return width, jnp.argmax(patch, axis=1), jnp.max(patch, axis=1), (width >= config.min_width) & ~stray & ~hit


def _certain_rejects(points, valid, part, origin, frame, depth, config: ProposalConfig):
    """(C,) poses that fail the exact test whatever their width turns out to be: a point inside the palm box for
    every width in [min_width, max_width], or a point of another part between the pads for every such width."""
    t, y, z = hand_coordinates(points, origin, frame)
    m, face = config.collision_margin, depth[:, None] - config.finger_length
    half_palm = config.palm_width / 2
    palm = ((t >= config.max_width / 2 - half_palm - m) & (t <= config.min_width / 2 + half_palm + m)
            & (jnp.abs(y) <= config.palm_depth / 2 + m) & (z <= face + m)
            & (z >= face - config.palm_height - config.approach_sweep - m))
    band = (jnp.abs(y) <= config.pad_width / 2) & (z >= face) & (z <= depth[:, None])
    other = (~part & band & (t > config.max_width / 2 - config.max_opening / 2)
             & (t < config.min_width / 2 + config.max_opening / 2))
    return jnp.any(valid & (palm | other), axis=1)


def grasp_palm_occlusion(cloud: SurfaceCloud, position, rotation, depth, config: ProposalConfig):
    """(K,) fraction of each grasp's swept palm behind seen surfaces of `cloud` (`grasp.visibility`)."""
    return palm_occlusion(cloud.points, cloud.valid, cloud.viewpoint, position, rotation, depth, config,
                          sweep=config.approach_sweep, bin_size=config.free_space_bin,
                          tolerance=config.free_space_tolerance)


def _seed_weights(cloud: SurfaceCloud, config: ProposalConfig):
    return jnp.where(cloud.part & cloud.valid, jnp.maximum(cloud.variation, config.seed_floor), 0.0)


@functools.partial(jax.jit, static_argnames="config")
def sample_grasps(key, cloud: SurfaceCloud, config: ProposalConfig) -> Proposals:
    """`config.num_grasps` grasp proposals (valid first) on `cloud.part`, checked against the whole cloud."""
    m = _count(config.grasp_candidates, config.chunk)
    k_seed, k_cone, k_spin, k_depth, k_screen = jax.random.split(key, 5)
    seeds = _sample_seeds(k_seed, _seed_weights(cloud, config), m)
    p0, n0 = cloud.points[seeds], cloud.normals[seeds]
    e1, e2 = orthonormal(-n0)  # closing axis: uniform in the friction cone around the inward normal
    k_cos, k_phi = jax.random.split(k_cone)
    cos_t = 1.0 - jax.random.uniform(k_cos, (m, 1)) * (1.0 - config.cone_cosine)
    phi = jax.random.uniform(k_phi, (m, 1), maxval=2 * jnp.pi)
    closing = cos_t * -n0 + jnp.sqrt(1 - cos_t ** 2) * (jnp.cos(phi) * e1 + jnp.sin(phi) * e2)
    view = unit(p0 - cloud.viewpoint)  # approach: the view ray projected off the closing axis, turned about it
    along_view = view - jnp.sum(view * closing, -1, keepdims=True) * closing
    fallback, _ = orthonormal(closing)
    base = jnp.where(jnp.linalg.norm(along_view, axis=-1, keepdims=True) > 0.2, unit(along_view), fallback)
    spin = jax.random.uniform(k_spin, (m, 1), minval=-config.approach_spread, maxval=config.approach_spread)
    approach = jnp.cos(spin) * base + jnp.sin(spin) * jnp.cross(closing, base)
    rotation = jnp.stack([closing, jnp.cross(approach, closing), approach], -1)
    depth = jax.random.uniform(k_depth, (m,), minval=config.depth_range[0], maxval=config.depth_range[1])

    order = jax.random.permutation(k_screen, cloud.valid.shape[0])  # screen: a random subset of real points
    subset = order[jnp.argsort(~cloud.valid[order], stable=True)][: config.screen_points]
    sub = (cloud.points[subset], cloud.valid[subset], cloud.part[subset])
    rejected = _chunked(lambda o, r, d: _certain_rejects(*sub, o, r, d, config), config.chunk, p0, rotation, depth)
    keep = jnp.argsort(rejected, stable=True)[: _count(config.grasp_screened, config.chunk)]
    seeds, p0, n0, closing, rotation, depth = (a[keep] for a in (seeds, p0, n0, closing, rotation, depth))
    full = (cloud.points, cloud.normals, cloud.valid, cloud.part)
    width, far, far_alignment, ok = _chunked(lambda o, r, d: _grasp_test(*full, o, r, d, config), config.chunk,
                                             p0, rotation, depth)
    if config.strict_antipodal:
        ok = ok & (far_alignment >= config.cone_cosine)
    if config.max_palm_occlusion < 1.0:
        ok = ok & (grasp_palm_occlusion(cloud, p0 + width[:, None] / 2 * closing, rotation, depth, config)
                   <= config.max_palm_occlusion)
    best = jnp.argsort(~ok, stable=True)[: config.num_grasps]
    width, ok = jnp.where(ok, width, 0.0)[best], ok[best]
    near_alignment = -jnp.sum(n0 * closing, -1)[best]
    return Proposals(
        position=p0[best] + width[:, None] / 2 * closing[best], rotation=rotation[best], width=width,
        depth=depth[best], contacts=jnp.stack([p0[best], cloud.points[far[best]]], 1),
        contact_index=jnp.stack([seeds[best], far[best]], 1).astype(jnp.int32),
        alignment=jnp.stack([near_alignment, jnp.where(ok, far_alignment[best], -1.0)], 1),
        kind=jnp.full(best.shape, int(ProposalKind.GRASP), jnp.int32), valid=ok)


@functools.partial(jax.jit, static_argnames="config")
def sample_pushes(key, cloud: SurfaceCloud, config: ProposalConfig) -> Proposals:
    """`config.num_pushes` push proposals (valid first): the closed hand's fingertips on a part point, approaching
    along its inward normal, checked against the whole cloud."""
    m = _count(config.push_candidates, config.chunk)
    k_seed, k_spin = jax.random.split(key)
    seeds = _sample_seeds(k_seed, jnp.where(cloud.part & cloud.valid, 1.0, 0.0), m)
    step = jnp.arange(m) * config.back_push_fraction  # spread evenly: valid-first truncation keeps both kinds
    back = jnp.floor(step + config.back_push_fraction) > jnp.floor(step)
    p, approach = cloud.points[seeds], jnp.where(back[:, None], 1.0, -1.0) * cloud.normals[seeds]
    e1, e2 = orthonormal(approach)
    spin = jax.random.uniform(k_spin, (m, 1), maxval=2 * jnp.pi)
    closing = jnp.cos(spin) * e1 + jnp.sin(spin) * e2
    rotation = jnp.stack([closing, jnp.cross(approach, closing), approach], -1)

    def test(origin, frame):
        x, y, z = hand_coordinates(cloud.points, origin, frame)
        inside = inside_hand(x, y, z, 0.0, -config.push_standoff, config.approach_sweep, config,
                             config.collision_margin)
        return ~jnp.any(cloud.valid & inside, axis=1)

    ok = _chunked(test, config.chunk, p, rotation)
    if config.push_edge_radius > 0:
        ok = ok & _chunked(lambda q, n: _push_support(cloud, q, n, config), config.chunk, p, cloud.normals[seeds])
    best = jnp.argsort(~ok, stable=True)[: config.num_pushes]
    index, count = seeds[best].astype(jnp.int32), best.shape[0]
    return Proposals(
        position=p[best], rotation=rotation[best], width=jnp.zeros(count), depth=jnp.zeros(count),
        contacts=jnp.stack([p[best], p[best]], 1), contact_index=jnp.stack([index, index], 1),
        alignment=jnp.ones((count, 2)), kind=jnp.full(count, int(ProposalKind.PUSH), jnp.int32), valid=ok[best])


def _push_support(cloud: SurfaceCloud, contacts, normals, config: ProposalConfig):
    """(C,) whether the part's points around each contact (C, 3) in the plane of its normal (C, 3) surround it:
    enough of them within `push_edge_radius`, their mean tangent offset under `push_edge_shift` of the radius."""
    radius = config.push_edge_radius
    offset = cloud.points[None] - contacts[:, None]  # (C, N, 3)
    along = jnp.einsum("cnk,ck->cn", offset, normals)
    tangent = offset - along[..., None] * normals[:, None]
    near = (cloud.valid & cloud.part)[None] & (jnp.linalg.norm(tangent, axis=-1) < radius) & (
        jnp.abs(along) < radius / 2)
    count = near.sum(axis=1)
    shift = jnp.linalg.norm(jnp.sum(jnp.where(near[..., None], tangent, 0.0), axis=1), axis=-1) / jnp.maximum(count, 1)
    return (count >= config.push_support_points) & (shift <= config.push_edge_shift * radius)


def resolve_part_mask(num_points: int, part=None, labels=None) -> np.ndarray:
    """(N,) bool mask of the part: `part` None (every point), a bool mask (N,), integer point indices (M,) (as
    `PartEstimate.point_indices`), or an integer id with per-point `labels` (N,) (as instance labels)."""
    if part is None:
        mask = np.ones(num_points, bool)
    elif np.ndim(part) == 0:
        if labels is None:
            raise ProposalError(f"part id {part} needs per-point labels (N,) to select its points")
        labels = np.asarray(labels)
        if labels.shape != (num_points,):
            raise ProposalError(f"labels must have shape ({num_points},), got {labels.shape}")
        mask = labels == int(part)
    else:
        array = np.asarray(part)
        if array.dtype == bool:
            if array.shape != (num_points,):
                raise ProposalError(f"part mask must have shape ({num_points},), got {array.shape}")
            mask = array
        elif np.issubdtype(array.dtype, np.integer) and array.ndim == 1:
            if array.size and (array.min() < 0 or array.max() >= num_points):
                raise ProposalError(f"part indices must lie in [0, {num_points}), got [{array.min()}, {array.max()}]")
            mask = np.zeros(num_points, bool)
            mask[array] = True
        else:
            raise ProposalError(f"part must be None, a bool mask, integer indices or an id, got {array.dtype} "
                                f"{array.shape}")
    if not mask.any():
        raise ProposalError(f"the part selects no points of the {num_points}-point cloud (empty part mask): "
                            "nothing to propose on")
    return mask


def surface_cloud(points, config: ProposalConfig = ProposalConfig(), *, part=None, labels=None, normals=None,
                  viewpoint=(0.0, 0.0, 0.0)) -> SurfaceCloud:
    """Check a cloud (N, 3), estimate its normals (PCA, oriented to `viewpoint`; outward `normals` (N, 3) given here
    replace them, the PCA surface variation is still the seed prior), select the part (`resolve_part_mask`) and pad
    to `config.point_bucket`. Host-side; errors name the input."""
    points = check_points(points)
    mask = resolve_part_mask(len(points), part, labels)
    viewpoint = np.asarray(viewpoint, np.float64)
    if viewpoint.shape != (3,) or not np.all(np.isfinite(viewpoint)):
        raise CloudError(f"viewpoint must be a finite (3,) point, got {viewpoint.tolist()}")
    estimated, variation = estimate_normals(points, config.normal_neighbours, viewpoint)
    if normals is not None:
        normals = check_points(normals, "normals")
        if normals.shape != points.shape:
            raise CloudError(f"normals must have the points' shape {points.shape}, got {normals.shape}")
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        if np.any(length < 1e-6):
            raise CloudError(f"normals has {int(np.sum(length < 1e-6))} zero vectors")
        estimated = normals / length
    size = -(-len(points) // config.point_bucket) * config.point_bucket
    pad = size - len(points)
    return SurfaceCloud(
        points=jnp.asarray(np.pad(points, ((0, pad), (0, 0))), jnp.float32),
        normals=jnp.asarray(np.pad(estimated, ((0, pad), (0, 0))), jnp.float32),
        variation=jnp.asarray(np.pad(variation, (0, pad)), jnp.float32),
        valid=jnp.asarray(np.arange(size) < len(points)), part=jnp.asarray(np.pad(mask, (0, pad))),
        viewpoint=jnp.asarray(viewpoint, jnp.float32))


def sample(key, cloud: SurfaceCloud, config: ProposalConfig = ProposalConfig()) -> Proposals:
    """Grasps then pushes (`num_grasps + num_pushes` rows, valid first within each kind) on `cloud.part`."""
    k_grasp, k_push = jax.random.split(key)
    kinds = ([sample_grasps(k_grasp, cloud, config)] if config.num_grasps else []) + (
        [sample_pushes(k_push, cloud, config)] if config.num_pushes else [])
    return concatenate(kinds)


def propose(key, points, config: ProposalConfig = ProposalConfig(), *, part=None, labels=None, normals=None,
            viewpoint=(0.0, 0.0, 0.0)) -> Proposals:
    """Proposals on one part of a cloud `points` (N, 3), in the cloud's frame: `sample(key, surface_cloud(...))`.
    Indices in `contact_index` refer to `points`. Deterministic for a fixed `key`."""
    return sample(key, surface_cloud(points, config, part=part, labels=labels, normals=normals,
                                     viewpoint=viewpoint), config)
