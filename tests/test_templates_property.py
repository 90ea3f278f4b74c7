"""Template quality bars kept over random valid designs, and across model kinds."""

import numpy as np
from hypothesis import HealthCheck, given, settings

from crossgauge.geometry import ParametricCrossing
from test_geometry import design_strategy
from test_templates import _cut_polyline, _edge_z


def _device_for(design, device):
    """The 1:15 device with its stations scaled to the crossing number (1:N noses scale)."""
    k = design.crossing_number / 15.0
    return device.model_copy(update=dict(first_station_mm=device.first_station_mm * k,
                                         last_station_mm=device.last_station_mm * k))


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                               HealthCheck.function_scoped_fixture])
@given(design=design_strategy)
def test_random_designs_keep_every_bar(design, tmp_path_factory, default_device):
    import ezdxf
    import trimesh

    from crossgauge.templates import build_plates, make_templates
    from crossgauge.templates.mesh_out import plate_in_place

    crossing = ParametricCrossing(design)
    device = _device_for(design, default_device)
    out = tmp_path_factory.mktemp("prop") / design.name
    m = make_templates(crossing, device, out, inputs={})
    for t in m["templates"]:
        doc, poly = _cut_polyline(out / t["files"]["dxf"])
        assert not ezdxf.readfile(out / t["files"]["dxf"]).audit().has_errors
        for a, b in t["bands_mm"]:
            y = np.linspace(a + 1e-3, b - 1e-3, max(int((b - a) / 0.2), 3))
            assert np.abs(_edge_z(poly, y, (a, b)) - crossing.exact_height(t["x_mm"], y)).max() <= 0.01
        assert trimesh.load(out / t["files"]["stl"]).is_watertight
    solid = crossing.solid(tolerance=0.005)
    for p in build_plates(crossing, device):
        body = plate_in_place(p.outline, device, p.x)
        band = sum(b - a for a, b in p.edge.bands)
        assert (body ^ solid).volume() / (band * device.edge_land_mm) < 0.01
        assert body.min_gap(solid, 1.0) < 0.01


def test_a_design_sampled_as_a_slice_csv_gives_the_same_templates(tmp_path, ref_crossing,
                                                                 default_device):
    """Two independent model paths: the parametric design, and its sections written as a
    slice CSV (the documented layout for measured crossings) and lofted back."""
    from crossgauge.geometry import load_crossing
    from crossgauge.profiles.profile import Profile
    from crossgauge.profiles.slices import SliceSet, write_slice_csv
    from crossgauge.templates import build_plates

    xs = np.arange(-1300.0, 1350.0, 2.0)  # dense, as a laser gauge would measure a nose
    profiles = []
    for x in xs:
        s = ref_crossing.section(x, max_step=0.25)
        profiles.append(Profile(name=f"x{x:.0f}", y=s.surface[:, 0], z=s.surface[:, 1]))
    path = write_slice_csv(SliceSet("ref-slices", xs, profiles), tmp_path / "ref_slices.csv")
    sliced = load_crossing(path)
    for p_ref, p_sl in zip(build_plates(ref_crossing, default_device), build_plates(sliced, default_device)):
        for a, b in p_ref.edge.bands:
            y = np.linspace(a + 0.5, b - 0.5, 50)
            bands = p_sl.edge.bands
            ok = ((y[:, None] > bands[:, 0]) & (y[:, None] < bands[:, 1])).any(axis=1)
            assert ok.mean() > 0.9  # the measured bands agree too
            z_ref = np.interp(y, p_ref.edge.edge[:, 0], p_ref.edge.edge[:, 1])
            z_sl = np.interp(y[ok], p_sl.edge.edge[:, 0], p_sl.edge.edge[:, 1])
            # Linear interpolation between slices 2 mm apart: within a few hundredths.
            assert np.abs(z_sl - z_ref[ok]).max() < 0.05
