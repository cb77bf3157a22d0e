"""The Dr.Jit kernel layer (``methods.kernels``) against independent numpy
computations: shadow rays against a closed-form blocker, the point-sample
shading against the per-lane formula written out here, and both invariant
under the block size that bounds their memory."""

import numpy as np
import pytest

from methods.kernels import point_shading, shadow_rays
from methods.raycast import RayCaster
from methods.work import Work, counting

# a floor at z = 0, a square blocker |x|, |y| < 1/2 at z = 1, the light at z = 2
BLOCKER = np.array([[[-0.5, -0.5, 1.0], [0.5, -0.5, 1.0], [0.5, 0.5, 1.0]],
                    [[-0.5, -0.5, 1.0], [0.5, 0.5, 1.0], [-0.5, 0.5, 1.0]],
                    [[-3.0, -3.0, 0.0], [3.0, -3.0, 0.0], [3.0, 3.0, 0.0]],
                    [[-3.0, -3.0, 0.0], [3.0, 3.0, 0.0], [-3.0, 3.0, 0.0]]])
END0, END1 = np.array([-1.0, 0.2, 2.0]), np.array([1.0, -0.1, 2.0])


def _blocker_truth(x, t):
    """Occlusion by the square, by hand: the ray from a floor point to a
    light point at z = 2 crosses z = 1 halfway. Also the distance of that
    crossing from the square's edges, to leave out lanes float32 may side
    either way on."""
    target = END0 + t[..., None] * (END1 - END0)
    if target.ndim == 2:
        target = np.broadcast_to(target[None], (len(x),) + target.shape)
    mid = 0.5 * (x[:, None, :] + target)
    margin = np.minimum(np.abs(np.abs(mid[..., 0]) - 0.5), np.abs(np.abs(mid[..., 1]) - 0.5))
    inside = (np.abs(mid[..., 0]) < 0.5) & (np.abs(mid[..., 1]) < 0.5)
    return inside, margin


@pytest.fixture(scope="module")
def floor_points():
    rng = np.random.default_rng(7)
    x = np.column_stack([rng.uniform(-2, 2, 3000), rng.uniform(-2, 2, 3000), np.zeros(3000)])
    return x, np.tile([0.0, 0.0, 1.0], (len(x), 1))


@pytest.mark.parametrize("per_point", [False, True])
def test_shadow_rays_against_the_closed_form_blocker(floor_points, per_point, monkeypatch):
    x, n = floor_points
    rng = np.random.default_rng(3)
    t = rng.random((len(x), 9)) if per_point else (np.arange(9) + 0.5) / 9
    caster = RayCaster(BLOCKER)
    monkeypatch.setattr(shadow_rays, "LANES", 4 * len(x))  # three blocks of samples, the last one short
    work = Work()
    with counting(work):
        mask = shadow_rays.shadow_ray_visibility(caster, x, n, END0, END1, t, 1e-5 * caster.extent)
    lit = mask.numpy()
    assert lit.shape == (len(x), 9) and mask.nbytes == lit.size and work.rays == lit.size
    occluded, margin = _blocker_truth(x, t)
    clear = margin > 1e-4
    assert clear.mean() > 0.99 and occluded[clear].any() and (~occluded[clear]).any()
    assert np.array_equal(lit[clear], ~occluded[clear])


def test_shadow_rays_do_not_depend_on_the_block_size(floor_points, monkeypatch):
    x, n = floor_points
    t = np.random.default_rng(5).random(13)
    caster = RayCaster(BLOCKER)
    whole = shadow_rays.shadow_ray_visibility(caster, x, n, END0, END1, t, 1e-5).numpy()
    monkeypatch.setattr(shadow_rays, "LANES", 1)  # one light sample a block
    assert np.array_equal(shadow_rays.shadow_ray_visibility(caster, x, n, END0, END1, t, 1e-5).numpy(), whole)


def _random_shading_inputs(rng, points=400, samples=11, per_point=False):
    x = rng.normal(size=(points, 3)) * [1.5, 1.5, 0.3]
    nrm = rng.normal(size=(points, 3)) + [0, 0, 2.0]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    view = rng.normal(size=(points, 3)) + [0, -1.0, 1.0]
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    kd = rng.uniform(0, 1, (points, 3))
    ks = np.where(rng.random(points)[:, None] < 0.5, 0.0, rng.uniform(0, 1, (points, 3)))
    n_exp = rng.choice([0.0, 1.0, 20.0, 1e3, 1e5], size=points)
    t = rng.random((points, samples) if per_point else samples)
    weight = rng.uniform(0.5, 1.5, samples)
    weight /= weight.sum()
    lit = rng.random((points, samples)) < 0.7
    return x, nrm, view, kd, ks, n_exp, t, weight, lit


def _reference_shading(x, nrm, view, kd, ks, n_exp, t, weight, lit, intensity):
    """The point-light sum, written out per lane in numpy (cos^n by ``np.power``)."""
    length = np.linalg.norm(END1 - END0)
    axis = (END1 - END0) / length
    target = END0 + t[..., None] * (END1 - END0)
    d = (target[None] if target.ndim == 2 else target) - x[:, None, :]
    dist = np.linalg.norm(d, axis=2)
    w = d / dist[..., None]
    cos_n = np.einsum("pkc,pc->pk", w, nrm)
    sin_phi = np.linalg.norm(np.cross(w, axis), axis=2)
    seen = lit & (cos_n > 0)
    g = np.where(seen, sin_phi * cos_n / dist ** 2, 0.0) * length * weight[None, :]
    r = 2 * np.einsum("pc,pc->p", nrm, view)[:, None] * nrm - view
    cos_a = np.einsum("pkc,pc->pk", w, r)
    lobe = np.where(cos_a > 0, np.power(np.maximum(cos_a, 0.0), n_exp[:, None]), 0.0)
    irradiance = g.sum(axis=1)[:, None] * intensity
    radiance = (kd / np.pi * irradiance
                + ks * ((n_exp + 2) / (2 * np.pi))[:, None] * (g * lobe).sum(axis=1)[:, None] * intensity)
    return irradiance, radiance, (seen * weight).sum(axis=1), int(seen.sum())


@pytest.mark.parametrize("per_point", [False, True])
def test_point_shading_against_the_per_lane_formula(rng, per_point, monkeypatch):
    inputs = _random_shading_inputs(rng, per_point=per_point)
    intensity = np.array([1.0, 0.5, 2.0])
    monkeypatch.setattr(point_shading, "LANES", 150)  # blocks of 150 points, the last one of 100
    irr, rad, vis, seen = point_shading.shade_point_samples(*inputs[:6], END0, END1, intensity, *inputs[6:])
    ref_irr, ref_rad, ref_vis, ref_seen = _reference_shading(*inputs, intensity)
    assert seen == ref_seen
    assert np.allclose(irr, ref_irr, rtol=1e-12, atol=0)
    assert np.allclose(rad, ref_rad, rtol=1e-11, atol=1e-300)
    assert np.allclose(vis, ref_vis, rtol=1e-14, atol=1e-15)
    assert (rad > ref_irr * inputs[3] / np.pi * 1.5).any()  # the specular term is really there


def test_point_shading_takes_the_shadow_ray_mask_and_any_block_size(floor_points, monkeypatch):
    x, n = floor_points
    t = (np.arange(7) + 0.5) / 7
    weight = np.full(7, 1 / 7)
    caster = RayCaster(BLOCKER)
    mask = shadow_rays.shadow_ray_visibility(caster, x, n, END0, END1, t, 1e-5)
    kd, ks = np.full((len(x), 3), 0.5), np.full((len(x), 3), 0.3)
    view = np.tile([0.0, -0.6, 0.8], (len(x), 1))
    n_exp = np.full(len(x), 50.0)
    args = (x, n, view, kd, ks, n_exp, END0, END1, np.ones(3), t, weight)
    on_device = point_shading.shade_point_samples(*args, mask)
    monkeypatch.setattr(point_shading, "LANES", 700)  # five blocks of points, the last one short
    from_numpy = point_shading.shade_point_samples(*args, mask.numpy())
    assert on_device[3] == from_numpy[3]
    for a, b in zip(on_device[:3], from_numpy[:3]):
        assert np.allclose(a, b, rtol=1e-14, atol=0)


def test_empty_inputs():
    caster = RayCaster(BLOCKER)
    empty = np.zeros((0, 3))
    assert shadow_rays.shadow_ray_visibility(caster, empty, empty, END0, END1, np.full(3, 0.5), 1e-5).numpy().shape \
        == (0, 3)
    irr, rad, vis, seen = point_shading.shade_point_samples(empty, empty, empty, empty, empty, np.zeros(0), END0, END1,
                                                            np.ones(3), np.full(3, 0.5), np.full(3, 1 / 3),
                                                            np.zeros((0, 3), bool))
    assert irr.shape == rad.shape == (0, 3) and vis.shape == (0,) and seen == 0
