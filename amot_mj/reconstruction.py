"""3D reconstruction from the cameras' detections: what VDM2C stands in for, measured.

Every camera that covers a target detects it in its image, and every target that two or more
cameras cover is triangulated from those detections:

- **Cameras.** The pinhole model of a MuJoCo camera at the render resolution: focal length
  ``f = (render_height / 2) / tan(fovy / 2)`` pixels on both axes (MuJoCo keeps square pixels
  and derives the horizontal field of view from the aspect), principal point at the image centre.
  The MuJoCo camera looks along -z of its frame with x right and y up; image coordinates are
  OpenCV's (u right, v down, origin at the top-left corner of the top-left pixel).
- **Detections** (`DETECTORS`): ``projection`` projects the target centre and adds Gaussian noise
  of ``detector_noise_px`` pixels on each axis; ``render`` takes the centroid of the target's
  pixels in the camera's segmentation render (the real pipeline; needs GL).
- **Triangulation.** Two views: OpenCV's ``cv2.triangulatePoints``; more: the linear least-squares
  DLT over every covering view (the stacked ``u p3 - p1``, ``v p3 - p2`` rows solved in the
  least-squares sense for X with its fourth coordinate 1, then re-solved with each view's rows
  divided by its depth there, which approximates the reprojection error).

The detector's noise comes from a generator of its own (`detector_rng`), seeded from the
episode's seed: the same seed gives the same errors, and the noise never touches the
environment's own generator, so turning it on or off leaves the trajectory unchanged.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from amot_mj.config import Config

DETECTORS = ("projection", "render")
DETECTOR_STREAM = 0xDE7EC7  # mixed into the episode seed for the detector's generator
SUCCESS_RADIUS = 0.5  # metres: a target-step "reconstructed within 0.5 m"


def focal_px(cfg: Config) -> float:
    """The focal length in pixels of every camera at the render resolution.

    Args:
        cfg: The config; its ``render_height`` and ``fovy_deg`` set the focal length.

    Returns:
        ``(render_height / 2) / tan(fovy / 2)`` in pixels.
    """
    return float(intrinsics(cfg)[0, 0])


def intrinsics(cfg: Config) -> np.ndarray:
    """K (3, 3) of every camera at the render resolution (read-only, cached).

    Args:
        cfg: The config; its ``render_width``, ``render_height`` and ``fovy_deg`` set K.

    Returns:
        (3, 3) float64 K, read-only and shared between calls: the focal length (`focal_px`) on
            both axes and the principal point at the image centre.
    """
    return _intrinsics(cfg.render_width, cfg.render_height, cfg.fovy_deg)


def projection_matrices(cfg: Config, cam_xpos, cam_xmat) -> np.ndarray:
    """P = K [R | t] (n, 3, 4) from MuJoCo's camera frames.

    Args:
        cfg: The config; its render resolution and ``fovy_deg`` give K (`intrinsics`).
        cam_xpos: (n, 3) camera positions in metres (MuJoCo's ``cam_xpos``).
        cam_xmat: (n, 9) camera rotations, local to world (MuJoCo's ``cam_xmat``).

    Returns:
        (n, 3, 4) float64 projection matrices from world points to OpenCV pixel coordinates.
    """
    c = np.asarray(cam_xpos, dtype=np.float64).reshape(-1, 3)
    rt = np.empty((len(c), 3, 4))
    rt[:, :, :3] = np.asarray(cam_xmat, dtype=np.float64).reshape(-1, 3, 3).transpose(0, 2, 1)
    rt[:, 1:, :3] *= -1.0  # MuJoCo camera axes (x right, y up, z back) -> OpenCV (y down, z ahead)
    rt[:, :, 3] = -(rt[:, :, :3] @ c[:, :, None])[..., 0]
    return intrinsics(cfg) @ rt


@functools.lru_cache(maxsize=64)
def _intrinsics(width: int, height: int, fovy_deg: float) -> np.ndarray:
    f = (height / 2) / math.tan(math.radians(fovy_deg) / 2)
    k = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
    k.flags.writeable = False
    return k


def project(P: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates (n, m, 2) of points (m, 3) in every camera.

    Args:
        P: (n, 3, 4) projection matrices (`projection_matrices`).
        points: (m, 3) world points in metres.

    Returns:
        (n, m, 2) pixel coordinates (u right, v down).
    """
    hom = np.concatenate([points, np.ones((len(points), 1))], axis=-1)
    x = np.einsum("nij,mj->nmi", P, hom)
    return x[..., :2] / x[..., 2:3]


def detect_projection(P: np.ndarray, target_pos: np.ndarray, covered: np.ndarray,
                      noise_px: float, rng: np.random.Generator | None) -> np.ndarray:
    """(n, m, 2) detections: the projected centres plus N(0, noise_px^2) per axis where
    ``covered``; NaN elsewhere. The noise is drawn for every (camera, target) pair, covered or
    not, so how many numbers the generator gives never depends on the coverage.

    Args:
        P: (n, 3, 4) projection matrices (`projection_matrices`).
        target_pos: (m, 3) target centres in metres.
        covered: (n, m) bool: which camera detects which target.
        noise_px: The noise's standard deviation in pixels on each axis; 0 (or less): no noise,
            and nothing is drawn.
        rng: The detector's generator (`detector_rng`); None only where ``noise_px`` is 0.

    Returns:
        (n, m, 2) detections (u, v) in pixels; NaN where the camera does not cover the target.

    Raises:
        ValueError: ``noise_px`` is above 0 and ``rng`` is None.
    """
    uv = project(P, np.asarray(target_pos, dtype=np.float64))
    if noise_px > 0:
        if rng is None:
            raise ValueError("detector noise needs a generator (detector_rng)")
        uv = uv + rng.normal(0.0, noise_px, size=uv.shape)
    return np.where(np.asarray(covered, dtype=bool)[..., None], uv, np.nan)


def detect_render(renderer, data, cameras, geom_ids, covered: np.ndarray,
                  scene_option) -> np.ndarray:
    """(n, m, 2) centroids of each target's pixels in each camera's segmentation render, NaN
    where the camera does not cover the target or sees none of its pixels.

    Args:
        renderer: A `mujoco.Renderer` of the arena's model at the render resolution
            (`amot_mj.drawing.offscreen.make_renderer`); its segmentation mode is switched on for
            the call and off again.
        data: The `mujoco.MjData` to draw, its kinematics and cameras up to date.
        cameras: The n cameras to render from, as ``Renderer.update_scene`` takes them (ids or
            names).
        geom_ids: (m,) the geom id of each target.
        covered: (n, m) bool: which camera detects which target; a camera that covers none is
            not rendered.
        scene_option: The `mujoco.MjvOption` that draws the arena
            (`amot_mj.drawing.offscreen.scene_option`).

    Returns:
        (n, m, 2) centroids (u, v) in pixels, measured from the top-left corner of the top-left
            pixel; NaN where not covered or not seen.
    """
    import mujoco

    covered = np.asarray(covered, dtype=bool)
    out = np.full(covered.shape + (2,), np.nan)
    renderer.enable_segmentation_rendering()
    try:
        for i, cam in enumerate(cameras):
            if not covered[i].any():
                continue
            renderer.update_scene(data, camera=cam, scene_option=scene_option)
            seg = renderer.render()
            is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
            for j in np.flatnonzero(covered[i]):
                rows, cols = np.nonzero(is_geom & (seg[..., 0] == geom_ids[j]))
                if len(rows):
                    out[i, j] = cols.mean() + 0.5, rows.mean() + 0.5  # pixel centres
    finally:
        renderer.disable_segmentation_rendering()
    return out


def triangulate(P: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """One point (3,) from v >= 2 views: cv2.triangulatePoints for two views, the linear
    least-squares DLT solution for more (rows ``u p3 - p1``, ``v p3 - p2``, solved for X with
    its fourth coordinate 1, then once more with each view's rows divided by its depth).

    Args:
        P: (v, 3, 4) projection matrices of the views.
        uv: (v, 2) the point's pixel coordinates in each view.

    Returns:
        (3,) the point in world coordinates, metres.

    Raises:
        ValueError: Fewer than two views.
    """
    if len(P) < 2:
        raise ValueError(f"triangulation needs at least two views, got {len(P)}")
    if len(P) == 2:
        X = cv2.triangulatePoints(P[0], P[1], uv[0].reshape(2, 1), uv[1].reshape(2, 1))[:, 0]
    else:
        A = np.concatenate([uv[:, :1] * P[:, 2] - P[:, 0], uv[:, 1:] * P[:, 2] - P[:, 1]])
        return _dlt_solve(A[None], P)[0]
    return X[:3] / X[3]


def reconstruct(P: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(m, 3) positions from detections; NaN rows for targets with fewer than two detections.

    Batched: one ``cv2.triangulatePoints`` call per camera pair that is the only pair seeing
    some targets, one batched least-squares solve for every target seen three or more times
    (rows of cameras that do not see a target are zero, which leaves its DLT solution
    unchanged).

    Args:
        P: (n, 3, 4) projection matrices (`projection_matrices`).
        uv: (n, m, 2) detections in pixels; NaN where camera i has no detection of target j.

    Returns:
        (m, 3) positions in metres; NaN rows for targets detected fewer than twice.
    """
    n, m = uv.shape[:2]
    out = np.full((m, 3), np.nan)
    seen = ~np.isnan(uv[..., 0])  # (n, m)
    count = seen.sum(axis=0)
    two = np.flatnonzero(count == 2)
    if len(two):
        first = seen[:, two].argmax(axis=0)  # the lower camera index of each pair
        second = n - 1 - seen[::-1, two].argmax(axis=0)
        code = first * n + second
        for c in np.unique(code):
            cols = two[code == c]
            a, b = divmod(int(c), n)
            X = cv2.triangulatePoints(P[a], P[b], np.ascontiguousarray(uv[a, cols].T),
                                      np.ascontiguousarray(uv[b, cols].T))
            out[cols] = (X[:3] / X[3]).T
    many = np.flatnonzero(count >= 3)
    if len(many):
        mask = seen[:, many, None]  # (n, k, 1)
        w = np.where(mask, uv[:, many], 0.0)  # (n, k, 2)
        p3 = P[:, None, 2]  # (n, 1, 4)
        rows = np.concatenate([(w[..., :1] * p3 - P[:, None, 0]) * mask,
                               (w[..., 1:] * p3 - P[:, None, 1]) * mask])  # (2n, k, 4)
        out[many] = _dlt_solve(rows.transpose(1, 0, 2), P)
    return out


def _dlt_solve(A: np.ndarray, P: np.ndarray | None = None) -> np.ndarray:
    """Least-squares X (k, 3) of the DLT systems A (k, 2v, 4) [X; 1] = 0 (rows ``u p3 - p1`` of
    views 0..v-1, then ``v p3 - p2``; zero rows, for views that do not see a target, drop out).

    The plain algebraic least squares weighs each view by its depth; given the views' P (v, 3, 4)
    the rows are then divided by each view's depth at the first solution and solved again, which
    approximates the reprojection error (docs/reconstruction.md gives its RMSE against the plain
    DLT's and unit-length rows')."""
    X = _normal_solve(A)
    if P is not None:
        depth = np.einsum("vj,kj->kv", P[:, 2, :3], X) + P[:, 2, 3]  # (k, v)
        w = 1.0 / np.where(np.abs(depth) > 1e-9, depth, 1.0)
        X = _normal_solve(A * np.concatenate([w, w], axis=1)[..., None])
    return X


def _normal_solve(A: np.ndarray) -> np.ndarray:
    a3, b = A[..., :3], -A[..., 3]
    lhs = np.einsum("kri,krj->kij", a3, a3)
    rhs = np.einsum("kri,kr->ki", a3, b)
    return np.linalg.solve(lhs, rhs[..., None])[..., 0]


def errors(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(m,) Euclidean errors in metres, NaN where the target was not reconstructed.

    Args:
        estimate: (m, 3) reconstructed positions in metres (`reconstruct`; NaN rows: not
            reconstructed).
        truth: (m, 3) true positions in metres.

    Returns:
        (m,) distances between estimate and truth in metres; NaN where not reconstructed.
    """
    return np.linalg.norm(np.asarray(estimate) - np.asarray(truth), axis=-1)


def summarise(errs: np.ndarray, reconstructed: np.ndarray | None = None,
              radius: float = SUCCESS_RADIUS) -> dict[str, float]:
    """Over target-steps (any shape): ``rmse``, ``median_error``, ``within`` and
    ``reconstructed``.

    Args:
        errs: Errors in metres, one per target-step, any shape.
        reconstructed: The boolean mask beside finite errors, of the same size (as the
            environment's info reports them, `as_reported`); None: NaN in ``errs`` marks what was
            not reconstructed.
        radius: Metres within which a reconstruction counts as a success (`SUCCESS_RADIUS`).

    Returns:
        {``rmse``, ``median_error``: over the reconstructed target-steps, metres (NaN if none);
            ``within``: the share of all target-steps reconstructed within ``radius`` (one that is
            not reconstructed counts as a failure); ``reconstructed``: the share reconstructed at
            all}; the two shares are NaN where ``errs`` is empty.

    Raises:
        ValueError: ``reconstructed`` and ``errs`` differ in size.
    """
    e = np.asarray(errs, dtype=np.float64).ravel()
    ok = np.isfinite(e) if reconstructed is None else np.asarray(reconstructed, bool).ravel()
    if ok.shape != e.shape:
        raise ValueError(f"reconstructed has {ok.size} entries for {e.size} errors")
    return {"rmse": float(np.sqrt(np.mean(e[ok] ** 2))) if ok.any() else float("nan"),
            "median_error": float(np.median(e[ok])) if ok.any() else float("nan"),
            "within": float(np.mean(ok & (np.where(ok, e, np.inf) <= radius)))
            if len(e) else float("nan"),
            "reconstructed": float(ok.mean()) if len(e) else float("nan")}


def as_reported(errs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(errors, reconstructed) from NaN-coded errors (`measure`).

    Args:
        errs: (m,) errors in metres, NaN where the target was not reconstructed.

    Returns:
        Two arrays: the errors with 0.0 where the target was not reconstructed (every entry
            finite, so equal seeds give equal infos), and the (m,) bool mask of the targets that
            were.
    """
    e = np.asarray(errs, dtype=np.float64)
    ok = np.isfinite(e)
    return np.where(ok, e, 0.0), ok


def detector_rng(seed: int | None, episode: int) -> np.random.Generator:
    """The detector's own generator for episode ``episode`` after a reset with ``seed``.

    Args:
        seed: The seed of the last seeded reset; None: left out of the generator's entropy.
        episode: The episode's index after that reset (0 for the reset's own episode).

    Returns:
        A new `numpy.random.Generator` seeded from (`DETECTOR_STREAM`, ``episode``, ``seed``).
    """
    entropy = [DETECTOR_STREAM, episode] + ([] if seed is None else [int(seed)])
    return np.random.default_rng(entropy)


def measure(cfg: Config, cam_xpos, cam_xmat, target_pos, covered, rng, noise_px=None,
            detector: str = "projection", render=None) -> np.ndarray:
    """(m,) reconstruction errors of one instant: detect, triangulate, compare with the truth.

    Args:
        cfg: The config: the cameras' intrinsics, and ``detector_noise_px`` as the default
            noise.
        cam_xpos: (n, 3) camera positions in metres.
        cam_xmat: (n, 9) camera rotations, local to world.
        target_pos: (m, 3) true target centres in metres.
        covered: (n, m) bool coverage matrix: which camera detects which target.
        rng: The detector's generator (`detector_rng`), which the projection detector's noise is
            drawn from.
        noise_px: The projection detector's noise in pixels per axis; None:
            ``cfg.detector_noise_px``.
        detector: ``"projection"`` (`detect_projection`) or ``"render"`` (`detect_render`).
        render: (renderer, data, cameras, geom_ids, scene_option) for ``detector="render"``
            (`detect_render`); unused otherwise.

    Returns:
        (m,) errors in metres; NaN for targets detected by fewer than two cameras.

    Raises:
        ValueError: An unknown ``detector``, or ``"render"`` without ``render``.
    """
    P = projection_matrices(cfg, cam_xpos, cam_xmat)
    if detector == "projection":
        noise = cfg.detector_noise_px if noise_px is None else noise_px
        uv = detect_projection(P, target_pos, covered, noise, rng)
    elif detector == "render":
        if render is None:
            raise ValueError("detector='render' needs (renderer, data, cameras, geom_ids, "
                             "scene_option)")
        renderer, data, cameras, geom_ids, option = render
        uv = detect_render(renderer, data, cameras, geom_ids, covered, option)
    else:
        raise ValueError(f"detector={detector!r} is not one of {DETECTORS}")
    return errors(reconstruct(P, uv), target_pos)
