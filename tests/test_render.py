"""Preview renderer: camera convention, ray casting against analytic boxes, object / scene grids."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image

from funart.errors import InputError
from funart.render import (
    AXIS_COLORS,
    BACKGROUND,
    FIE_COLORS,
    KIND_COLORS,
    default_states,
    draw_segments,
    intrinsics,
    joint_axis_segments,
    look_at,
    project,
    raycast,
    render_meshes,
    render_object_states,
    render_scene,
    save_png,
    state_bounds,
)
from funart.scene import ArticulatedObject, FunctionalElement, Joint, Part, Room, SceneGraph
from funart.geometry import make_transform
from _helpers import box_between

W, H = 160, 120


def _cabinet(name: str = "cab") -> ArticulatedObject:
    """0.6 x 0.4 x 0.8 m cabinet, front -Y: a door (left hinge) with a handle, a drawer."""
    base = box_between((-0.3, -0.2, 0.0), (0.3, 0.2, 0.8))
    door_mesh = trimesh.util.concatenate([box_between((-0.3, -0.22, 0.4), (0.3, -0.2, 0.8)), box_between((0.2, -0.26, 0.5), (0.24, -0.22, 0.7))])
    handle = FunctionalElement("door0_handle0", "handle", face_indices=np.arange(12, 24))
    door = Part("door0", "door", Joint("revolute", (0, 0, -1), (-0.3, -0.21, 0.6), 0.0, np.pi / 2), mesh=door_mesh, fies=[handle])
    drawer = Part("drawer0", "drawer", Joint("prismatic", (0, -1, 0), (0, 0, 0.2), 0.0, 0.3), mesh=box_between((-0.28, -0.21, 0.05), (0.28, 0.18, 0.35)))
    return ArticulatedObject(name, "base_cabinet", base_mesh=base, parts=[door, drawer])


def _mask(img: np.ndarray, rgb, tol: int = 0) -> np.ndarray:
    return np.all(np.abs(img.astype(int) - np.asarray(rgb)) <= tol, axis=-1)


def test_look_at_is_opencv():
    T = look_at((0.0, -2.0, 0.0), (0.0, 0.0, 0.0))
    np.testing.assert_allclose(T[:3, 0], (1, 0, 0), atol=1e-12)  # x right
    np.testing.assert_allclose(T[:3, 1], (0, 0, -1), atol=1e-12)  # y down
    np.testing.assert_allclose(T[:3, 2], (0, 1, 0), atol=1e-12)  # z forward
    np.testing.assert_allclose(T[:3, 3], (0, -2, 0))
    K = intrinsics(W, H)
    uv, z = project(np.array([[0, 0, 0], [0.5, 0, 0], [0, 0, 0.5]]), K, T)
    np.testing.assert_allclose(uv[0], (W / 2, H / 2))
    assert uv[1, 0] > W / 2 and uv[2, 1] < H / 2  # +X to the right, +Z up in the image
    np.testing.assert_allclose(z, 2.0)
    T_top = look_at((0, 0, 3), (0, 0, 0))  # up parallel to the view: falls back to +Y
    assert np.all(np.isfinite(T_top)) and abs(np.linalg.det(T_top[:3, :3]) - 1) < 1e-12
    with pytest.raises(ValueError):
        look_at((1, 1, 1), (1, 1, 1))


def test_raycast_box_depth_and_silhouette():
    K = intrinsics(W, H, fov_x_deg=60.0)
    T = look_at((0.0, -3.0, 0.0), (0.0, 0.0, 0.0))
    hits = raycast([box_between((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))], K, T, W, H)
    assert hits.depth[H // 2, W // 2] == pytest.approx(2.5, abs=1e-4)  # front face at y = -0.5
    assert hits.mesh_index[0, 0] == -1 and np.isinf(hits.depth[0, 0])
    hit = hits.mesh_index == 0
    expected_width = 2 * K[0, 0] * 0.5 / 2.5  # the front face's projected width, px
    assert abs(hit[H // 2].sum() - expected_width) <= 2
    assert abs(hit[:, W // 2].sum() - expected_width) <= 2  # square pixels
    np.testing.assert_allclose(np.abs(hits.normal[H // 2, W // 2]), (0, 1, 0), atol=1e-6)


def test_render_meshes_colours_and_two_sided_shading():
    K = intrinsics(W, H)
    T = look_at((0.0, -3.0, 0.0), (0.0, 0.0, 0.0))
    box = box_between((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))
    img = render_meshes([box], [(200, 40, 40)], K, T, W, H)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    assert tuple(img[0, 0]) == BACKGROUND
    c = img[H // 2, W // 2].astype(int)
    assert c[0] > c[1] and c[0] > c[2] and c[0] > 150  # lit red
    flipped = trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False)
    np.testing.assert_array_equal(render_meshes([flipped], [(200, 40, 40)], K, T, W, H), img)  # normals ignored in sign
    per_face = np.tile([0, 0, 255], (len(box.faces), 1))
    img2 = render_meshes([box], [per_face], K, T, W, H)
    assert img2[H // 2, W // 2, 2] > 150 and img2[H // 2, W // 2, 0] == 0
    assert tuple(render_meshes([], [], K, T, W, H)[H // 2, W // 2]) == BACKGROUND
    with pytest.raises(InputError, match="colour"):
        render_meshes([box], [np.zeros((3, 3))], K, T, W, H)
    with pytest.raises(InputError, match="K must be"):
        render_meshes([box], [(1, 2, 3)], np.eye(3) * 0, T, W, H)


def test_draw_segments_projects_and_clips():
    K = intrinsics(W, H)
    T = look_at((0.0, -2.0, 0.0), (0.0, 0.0, 0.0))
    img = np.full((H, W, 3), 255, np.uint8)
    out = draw_segments(img, np.array([[[-0.3, 0, 0], [0.3, 0, 0]]]), K, T, (255, 0, 0))
    red = _mask(out, (255, 0, 0))
    rows, cols = np.nonzero(red)
    assert abs(rows.mean() - H / 2) < 2  # a horizontal line through the centre
    uv, _ = project(np.array([[-0.3, 0, 0], [0.3, 0, 0]]), K, T)
    assert cols.min() <= uv[0, 0] + 4 and cols.max() >= uv[1, 0] - 4
    assert (img == 255).all()  # the input is not modified
    behind = draw_segments(img, np.array([[[0, -3, 0], [0, -4, 0]]]), K, T)
    assert (behind == 255).all()  # entirely behind the camera: nothing drawn
    crossing = draw_segments(img, np.array([[[0, -3, 0.2], [0, 1, 0.2]]]), K, T)
    assert (crossing != 255).any()  # clipped at the near plane, the visible half is drawn


def test_object_states_grid_colours_and_axes():
    obj = _cabinet()
    states, labels = default_states(obj)
    assert labels == ["rest", "half open", "open"]
    assert states[2] == {"door0": pytest.approx(np.pi / 2), "drawer0": pytest.approx(0.3)}
    img = render_object_states(obj, width=W, height=H, views=("front",))
    assert img.shape == (H + 4, 3 * W + 8, 3)
    rest, opened = img[2 : 2 + H, 2 : 2 + W], img[2 : 2 + H, 2 * W + 6 : 3 * W + 6]
    assert _has_hue(rest, FIE_COLORS["handle"])
    assert _has_hue(rest, KIND_COLORS["rotational"]) and _has_hue(rest, AXIS_COLORS["rotational"])
    assert not np.array_equal(rest, opened)
    plain = render_object_states(obj, [{}], labels=["rest"], width=W, height=H, views=("front",), draw_axes=False)
    assert not _has_hue(plain, AXIS_COLORS["rotational"], tol=10)
    two_views = render_object_states(obj, [{}, {"door0": 1.0}], width=W, height=H, views=("front_left", (1.0, -1.0, 0.5)))
    assert two_views.shape == (2 * H + 6, 2 * W + 6, 3)
    with pytest.raises(InputError, match="unknown view"):
        render_object_states(obj, views=("nowhere",), width=W, height=H)
    with pytest.raises(InputError, match="labels"):
        render_object_states(obj, [{}], labels=["a", "b"], width=W, height=H)


def _hue_mask(img: np.ndarray, rgb, tol: int = 40) -> np.ndarray:
    """(H, W) bool: pixels that are a shade (a scaled copy) of ``rgb``."""
    px = img[..., :3].astype(float)
    ref = np.asarray(rgb, float)
    scale = (px @ ref) / (ref @ ref)
    return (scale > 0.3) & (np.abs(px - scale[..., None] * ref).max(-1) < tol * 0.5)


def _has_hue(img: np.ndarray, rgb, tol: int = 40) -> bool:
    return bool(_hue_mask(img, rgb, tol).any())


def test_upright_in_the_front_view():
    """A red top on a grey body: the red pixels are above (smaller rows than) the grey ones."""
    body = box_between((-0.2, -0.2, 0.0), (0.2, 0.2, 1.0))
    top = Part("lid0", "lid", Joint("revolute", (1, 0, 0), (0, 0.2, 1.0), -1.0, 0.0), mesh=box_between((-0.2, -0.2, 1.0), (0.2, 0.2, 1.05)))
    obj = ArticulatedObject("tower", "box", base_mesh=body, parts=[top])
    img = render_object_states(obj, [{}], labels=["rest"], width=W, height=H, views=("front",), draw_axes=False)[16 : 2 + H, 2 : 2 + W]  # below the label
    orange = np.nonzero(_hue_mask(img, KIND_COLORS["rotational"]))
    grey = np.nonzero(np.all(np.abs(img.astype(int) - img[..., :1].astype(int)) < 3, axis=-1) & (img[..., 0] < 240) & (img[..., 0] > 60))
    assert orange[0].size and grey[0].size
    assert orange[0].mean() < grey[0].mean()
    ys, xs = grey
    assert ys.max() - ys.min() > 1.5 * (xs.max() - xs.min())  # taller than wide


def test_joint_axis_segments_follow_the_parent():
    obj = _cabinet()
    knob = Part("knob0", "knob", Joint("continuous", (0, -1, 0), (0.0, -0.21, 0.3), parent="drawer0"), mesh=box_between((-0.02, -0.25, 0.28), (0.02, -0.21, 0.32)))
    obj = ArticulatedObject("cab", "base_cabinet", base_mesh=obj.base_mesh, parts=[*obj.parts, knob])
    segs = {s.part: s for s in joint_axis_segments(obj, {"drawer0": 0.2})}
    assert set(segs) == {"door0", "drawer0", "knob0"}
    d = segs["door0"].p1 - segs["door0"].p0
    assert abs(d[2]) == pytest.approx(np.linalg.norm(d))  # vertical hinge
    # the knob axis moved out with the drawer by 0.2 m along -Y
    assert segs["knob0"].p0[1] < -0.21 - 0.2 + 1e-9 or segs["knob0"].p1[1] < -0.21 - 0.2 + 1e-9
    k = segs["knob0"]
    assert np.allclose(k.p0[[0, 2]], (0.0, 0.3)) and np.allclose(k.p1[[0, 2]], (0.0, 0.3))
    b = state_bounds(obj, [{}, {"drawer0": 0.3}])
    assert b[0][1] == pytest.approx(-0.25 - 0.3)


def test_render_scene_cuts_away_near_walls():
    a = _cabinet("cab_a")
    a.T_world_obj = make_transform(translation=(1.0, 2.6, 0.0))
    b = _cabinet("cab_b")
    b.T_world_obj = make_transform(translation=(2.0, 2.6, 0.0))
    scene = SceneGraph("room0", [a, b], room=Room(3.0, 3.0))
    img = render_scene(scene, width=W, height=H, draw_axes=True)
    assert img.shape == (H + 4, 2 * W + 6, 3)
    first = img[2 : 2 + H, 2 : 2 + W]
    assert _has_hue(first, KIND_COLORS["rotational"])  # the objects are visible through the cut-away walls
    assert _has_hue(first, AXIS_COLORS["rotational"])
    assert not np.array_equal(first, img[2 : 2 + H, W + 4 : 2 * W + 4])
    no_room = render_scene(SceneGraph("free", [a]), width=W, height=H, views=((0.0, -1.0, 0.5),))
    assert no_room.shape == (H + 4, W + 4, 3) and _has_hue(no_room, KIND_COLORS["rotational"])


def test_save_png_roundtrip_and_errors(tmp_path):
    img = (np.arange(H * W * 3) % 251).astype(np.uint8).reshape(H, W, 3)
    path = save_png(tmp_path / "sub" / "a.png", img)
    np.testing.assert_array_equal(np.asarray(Image.open(path)), img)
    assert [p.name for p in path.parent.iterdir()] == ["a.png"]  # no temp file left behind
    with pytest.raises(InputError, match="uint8"):
        save_png(tmp_path / "b.png", img.astype(np.float32))


def test_render_partnet_object(partnet_dir):
    from funart.datasets.partnet_mobility import load_partnet_mobility

    obj = load_partnet_mobility(partnet_dir / "44781")
    img = render_object_states(obj, width=W, height=H)
    assert _has_hue(img, KIND_COLORS["prismatic"]) and _has_hue(img, KIND_COLORS["rotational"]) and _has_hue(img, FIE_COLORS["handle"])
