"""What the frames draw over a MuJoCo render: the overview camera fitted to the arena, points
projected through a rendered scene's camera, target markers with their IDs, dashed assignment
lines, and the legend that tells them apart from the frustums."""

from __future__ import annotations

import math

import cv2
import mujoco
import numpy as np

MARKER_RADIUS = 6  # px: a marker is 2 * 6 + 1 = 13 px across, plus its outline
ASSIGN_RGB = (255, 255, 255)  # assignment lines: white dashes on a dark outline
OUTLINE = (15, 15, 20)
DASH, GAP = 8, 6  # px of a dash and of the gap after it
OVERVIEW_AZIMUTH = 90.0  # degrees: looking north, square to the arena's south edge
OVERVIEW_ELEVATION = -55.0  # degrees below the horizon


def _free_frame(azimuth: float, elevation: float):
    """(forward, up, right) unit vectors of a MuJoCo free camera."""
    az, el = math.radians(azimuth), math.radians(elevation)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    return forward, up, np.cross(forward, up)


def fit_overview(arena_size: float, points, width: int, height: int, fovy_deg: float,
                 margin: float = 0.02, elevation: float = OVERVIEW_ELEVATION) -> mujoco.MjvCamera:
    """A free camera that frames the arena (the corners of its ground and ``points``, (k, 3):
    the cameras' mounts on the ground) to fill a ``width`` x ``height`` view, leaving ``margin``
    of it at the tightest side. The cameras stand high above a wide arena (50 m over 100 m by
    default): framing them too would leave two thirds of the view to the sky, so a far camera
    may stand above the picture; its frustum and assignment lines run out of the frame toward
    it, and `camera_tags` names it at the edge."""
    s = float(arena_size)
    pts = np.array([[x, y, 0.0] for x in (0, s) for y in (0, s)] + list(np.reshape(points,
                                                                              (-1, 3))), float)
    forward, up, right = _free_frame(OVERVIEW_AZIMUTH, elevation)
    t = math.tan(math.radians(fovy_deg) / 2)
    aspect = width / height
    lookat = np.array([s / 2, s / 2, 0.0])

    def ndc(distance, look):
        v = pts - (look - distance * forward)
        z = v @ forward
        return (v @ right) / (z * t * aspect), (v @ up) / (z * t)

    distance = 2.0 * s
    for _ in range(3):  # fit the distance, then centre the picture on the points, again
        lo, hi = 0.2 * s, 20.0 * s
        for _ in range(50):
            mid = (lo + hi) / 2
            x, y = ndc(mid, lookat)
            if max(np.abs(x).max(), np.abs(y).max()) > 1 - margin:
                lo = mid
            else:
                hi = mid
        distance = hi
        x, y = ndc(distance, lookat)
        z_mid = float(np.mean((pts - (lookat - distance * forward)) @ forward))
        lookat = lookat + right * (x.max() + x.min()) / 2 * z_mid * t * aspect \
            + up * (y.max() + y.min()) / 2 * z_mid * t
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance = distance
    cam.azimuth, cam.elevation = OVERVIEW_AZIMUTH, elevation
    return cam


def project(scene: mujoco.MjvScene, points, width: int, height: int):
    """Pixel coordinates (k, 2) of world ``points`` (k, 3) in the picture of ``scene`` as last
    updated (its left camera: position, forward, up and frustum), and whether each lies in front
    of the camera."""
    cam = scene.camera[0]
    pos, fwd, up = (np.array(v, float) for v in (cam.pos, cam.forward, cam.up))
    right = np.cross(fwd, up)
    v = np.asarray(points, float).reshape(-1, 3) - pos
    z = v @ fwd
    front = z > cam.frustum_near
    zs = np.where(front, z, 1.0)
    x = (v @ right) * cam.frustum_near / zs
    y = (v @ up) * cam.frustum_near / zs
    half = 0.5 * (width / height) * (cam.frustum_top - cam.frustum_bottom)
    u = (x - (cam.frustum_center - half)) / (2 * half) * width
    w = (cam.frustum_top - y) / (cam.frustum_top - cam.frustum_bottom) * height
    return np.stack([u, w], axis=1), front


def _rgb255(rgb01) -> tuple[int, int, int]:
    return tuple(int(round(255 * c)) for c in rgb01[:3])


def text(img, s: str, org, scale: float, colour=(255, 255, 255)) -> None:
    """``s`` at ``org`` on a dark box, readable on any background."""
    if not s:
        return
    (w, h), base = cv2.getTextSize(s, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = int(org[0]), int(org[1])
    cv2.rectangle(img, (x - 2, y - h - 2), (x + w + 2, y + base), (20, 20, 24), -1)
    cv2.putText(img, s, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


def marker(img, uv, rgb01, label: str, filled: bool = True, scale: float = 0.35) -> None:
    """A target's marker at pixel ``uv``: a disc of its coverage colour (a ring where ``filled``
    is False) on a dark outline, its ID beside it."""
    x, y = int(round(uv[0])), int(round(uv[1]))
    colour = _rgb255(rgb01)
    cv2.circle(img, (x, y), MARKER_RADIUS + 1, OUTLINE, -1 if filled else 3, cv2.LINE_AA)
    if filled:
        cv2.circle(img, (x, y), MARKER_RADIUS, colour, -1, cv2.LINE_AA)
    else:
        cv2.circle(img, (x, y), MARKER_RADIUS, colour, 2, cv2.LINE_AA)
    text(img, label, (x + MARKER_RADIUS + 3, y + 4), scale)


def markers(img, uv, front, rgba, labels, filled=None) -> None:
    """`marker` for every point in front of the camera whose centre lies in ``img``."""
    h, w = img.shape[:2]
    for j, (p, ok) in enumerate(zip(uv, front, strict=True)):
        if ok and 0 <= p[0] < w and 0 <= p[1] < h:
            marker(img, p, rgba[j], labels[j], True if filled is None else bool(filled[j]))


def clip_segment(a, b, width: int, height: int):
    """The part ``(a', b')`` of the pixel segment a -> b inside [0, width] x [0, height]
    (Liang-Barsky), or None where none of it is."""
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        return None
    d = b - a
    t0, t1 = 0.0, 1.0
    for p, q in ((-d[0], a[0]), (d[0], width - a[0]), (-d[1], a[1]), (d[1], height - a[1])):
        if p == 0:
            if q < 0:
                return None
            continue
        r = q / p
        if p < 0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return None
    return a + t0 * d, a + t1 * d


def dashed(img, a, b, colour=ASSIGN_RGB, width: int = 2) -> None:
    """A dashed segment from pixel ``a`` to ``b``: dashes of ``colour`` on a dark outline."""
    h, w = img.shape[:2]
    seg = clip_segment(np.asarray(a, float), np.asarray(b, float), w, h)
    if seg is None:
        return
    a, b = seg
    length = float(np.linalg.norm(b - a))
    if length < 1:
        return
    step = (b - a) / length
    for lay, wid in ((OUTLINE, width + 2), (colour, width)):
        s = 0.0
        while s < length:
            e = min(s + DASH, length)
            p, q = a + step * s, a + step * e
            cv2.line(img, (int(p[0]), int(p[1])), (int(q[0]), int(q[1])), lay, wid, cv2.LINE_AA)
            s = e + GAP


def camera_tags(img, uv, front, names, colours) -> None:
    """Each camera's name at its projected position, held inside the picture (at the edge the
    lines toward a camera outside it leave by)."""
    h, w = img.shape[:2]
    for p, ok, name, rgb in zip(uv, front, names, colours, strict=True):
        if not ok:
            continue
        x = int(np.clip(p[0], 4, w - 44))
        y = int(np.clip(p[1] - 8, 40, h - 30))
        text(img, name, (x, y), 0.4, _rgb255(rgb))


def legend(img, count_rgba, assignment: bool, frustum_rgb, scale: float = 0.42) -> None:
    """The key along the bottom, in rows that fit the picture's width: coverage colours, a
    frustum edge and (with an assignment) the dashed assignment line."""
    h, w = img.shape[:2]

    def disc(x, y, k):
        cv2.circle(img, (x + 6, y - 4), MARKER_RADIUS + 1, OUTLINE, -1, cv2.LINE_AA)
        cv2.circle(img, (x + 6, y - 4), MARKER_RADIUS, _rgb255(count_rgba[k]), -1, cv2.LINE_AA)

    def edge(x, y):
        cv2.line(img, (x, y - 4), (x + 22, y - 4), OUTLINE, 4, cv2.LINE_AA)
        cv2.line(img, (x, y - 4), (x + 22, y - 4), _rgb255(frustum_rgb), 2, cv2.LINE_AA)

    items = [(lambda x, y, k=k: disc(x, y, k), 16, name)
             for k, name in enumerate(("0 cams", "1 cam", "2+ cams"))]
    items.append((edge, 28, "frustum"))
    if assignment:
        items.append((lambda x, y: dashed(img, (x, y - 4), (x + 26, y - 4)), 32,
                      "assigned cam -> target"))
    rows, row, used = [], [], 8
    for item in items:
        width = item[1] + cv2.getTextSize(item[2], cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] + 14
        if row and used + width > w:
            rows.append(row)
            row, used = [], 8
        row.append((item, width))
        used += width
    rows.append(row)
    for r, row in enumerate(reversed(rows)):
        y, x = h - 10 - 20 * r, 8
        for (draw, pad, name), width in row:
            draw(x, y)
            text(img, name, (x + pad, y), scale)
            x += width
