"""The flow node's tracker (pyramidal Lucas-Kanade in Rust, `flow_points` example) against OpenCV's
`calcOpticalFlowPyrLK` on the same frame pairs and the same points, with the same settings:
textured scenes moved by known shifts (whole pixels and fractions). Both must find the shift; their
endpoints must agree closely, and their mean directions within 3 degrees."""
import json
import math
import subprocess

import cv2
import numpy as np
import pytest

from conftest import example_binary

W, H = 320, 240
SHIFTS = [(3.0, -2.0), (-5.5, 4.25), (8.0, 7.0), (0.6, 0.3)]


def texture(seed: int) -> np.ndarray:
    """Smooth value noise, 0-255 float: three octaves of random lattices, bicubically enlarged."""
    rng = np.random.default_rng(seed)
    out = np.zeros((H + 64, W + 64), np.float32)
    for cell, amp in ((24, 1.0), (12, 0.6), (6, 0.36)):
        small = rng.random(((H + 64) // cell + 2, (W + 64) // cell + 2)).astype(np.float32)
        big = cv2.resize(small, (small.shape[1] * cell, small.shape[0] * cell), interpolation=cv2.INTER_CUBIC)
        out += amp * big[: H + 64, : W + 64]
    return 255 * (out - out.min()) / (out.max() - out.min())


def pair(seed: int, shift: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Frame A and frame B = A's content moved by `shift` px (x right, y down)."""
    t = texture(seed)
    m_a = np.float32([[1, 0, -32], [0, 1, -32]])
    m_b = np.float32([[1, 0, shift[0] - 32], [0, 1, shift[1] - 32]])
    a = cv2.warpAffine(t, m_a, (W, H), flags=cv2.INTER_CUBIC)
    b = cv2.warpAffine(t, m_b, (W, H), flags=cv2.INTER_CUBIC)
    return np.clip(a, 0, 255).astype(np.uint8), np.clip(b, 0, 255).astype(np.uint8)


def opencv_displacements(a, b, points: np.ndarray) -> list:
    """OpenCV with the node's settings: 3 levels, 15x15, 20 iterations or 0.01 px, the same
    forward-backward check (back within 1 px)."""
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 0.01)
    p0 = points.reshape(-1, 1, 2).astype(np.float32)
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(a, b, p0, None, winSize=(15, 15), maxLevel=2, criteria=crit)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(b, a, p1, None, winSize=(15, 15), maxLevel=2, criteria=crit)
    out = []
    for i in range(len(points)):
        ok = st1[i, 0] == 1 and st2[i, 0] == 1 and np.hypot(*(back[i, 0] - p0[i, 0])) <= 1.0
        out.append((p1[i, 0] - p0[i, 0]).tolist() if ok else None)
    return out


def mean_direction(vectors) -> float:
    v = np.array(vectors)
    return math.degrees(math.atan2(v[:, 1].mean(), v[:, 0].mean()))


@pytest.mark.parametrize("shift", SHIFTS)
def test_rust_lucas_kanade_agrees_with_opencv(tmp_path, shift):
    a, b = pair(7, shift)
    cv2.imwrite(str(tmp_path / "a.png"), a)
    cv2.imwrite(str(tmp_path / "b.png"), b)
    r = subprocess.run([example_binary("flow_points"), str(tmp_path / "a.png"), str(tmp_path / "b.png"), "16"],
                       capture_output=True, text=True, timeout=60, check=True)
    ours = json.loads(r.stdout)
    points = np.array(ours["points"], np.float32)
    theirs = opencv_displacements(a, b, points)
    both = [(o, t) for o, t in zip(ours["displacements"], theirs) if o is not None and t is not None]
    assert len(both) >= 0.9 * len(points), f"{len(both)} of {len(points)} points tracked by both"
    endpoint = np.array([np.hypot(o[0] - t[0], o[1] - t[1]) for o, t in both])
    truth = np.array([np.hypot(o[0] - shift[0], o[1] - shift[1]) for o, _ in both])
    print(f"shift {shift}: {len(both)} points; endpoint difference ours-OpenCV mean {endpoint.mean():.4f} px, "
          f"p99 {np.percentile(endpoint, 99):.4f} px; ours against the shift mean {truth.mean():.4f} px")
    assert endpoint.mean() < 0.05 and np.percentile(endpoint, 99) < 0.3, endpoint.mean()
    assert truth.mean() < 0.1, truth.mean()
    d_ours, d_cv = mean_direction([o for o, _ in both]), mean_direction([t for _, t in both])
    assert abs(d_ours - d_cv) < 3.0, (d_ours, d_cv)
    if math.hypot(*shift) >= 2.0:
        # against the nominal shift only where a twentieth of a pixel (what warpAffine's fixed-point
        # interpolation leaves of a sub-pixel shift, for both trackers alike) is under 2 degrees
        d_true = math.degrees(math.atan2(shift[1], shift[0]))
        assert abs(d_ours - d_true) < 3.0, (d_ours, d_true)
