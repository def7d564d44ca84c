"""The drive parameter study (2.5): the reference's findings."""
import pytest

from antid.analytical.antennas import load_antenna
from antid.analytical.study import drive_study, study_curves
from antid.errors import AntidError

FACTORS = [0.01, 0.1, 1, 10, 100]


@pytest.fixture(scope="module")
def cfg():
    return load_antenna("dsn34")


@pytest.fixture(scope="module")
def k_g(cfg):
    return {r.factor: r for r in drive_study(cfg, "k_g", FACTORS)}


@pytest.fixture(scope="module")
def J_m(cfg):
    return {r.factor: r for r in drive_study(cfg, "J_m", FACTORS)}


def test_gearbox_stiffness(k_g):
    for r in k_g.values():
        print(f"k_g x{r.factor:g}: bandwidth {r.bandwidth_hz:.3f} Hz, drive {r.drive_resonance_hz:.3f} Hz "
              f"({r.drive_peak_db:.1f} dB), structure {r.structural_fundamental_hz:.3f} Hz")
    nom = k_g[1]
    for x in (10, 100):
        assert k_g[x].drive_resonance_hz > nom.drive_resonance_hz and k_g[x].bandwidth_hz > nom.bandwidth_hz
    assert k_g[100].drive_resonance_hz > k_g[10].drive_resonance_hz
    assert k_g[0.01].bandwidth_hz < k_g[0.1].bandwidth_hz < 0.7 * nom.bandwidth_hz  # drops sharply
    assert k_g[0.01].drive_resonance_hz < k_g[0.1].drive_resonance_hz < nom.drive_resonance_hz


def test_motor_inertia(J_m):
    for r in J_m.values():
        print(f"J_m x{r.factor:g}: bandwidth {r.bandwidth_hz:.3f} Hz, structure {r.structural_fundamental_hz:.3f} Hz")
    nom = J_m[1]
    for x in (0.1, 0.01):
        assert J_m[x].bandwidth_hz == pytest.approx(nom.bandwidth_hz, rel=0.05)
    assert J_m[100].bandwidth_hz < J_m[10].bandwidth_hz < nom.bandwidth_hz
    for r in J_m.values():
        assert r.structural_fundamental_hz == pytest.approx(nom.structural_fundamental_hz, rel=0.05)


def test_plot_and_bad_parameter(cfg, tmp_path):
    from antid.plots import plot_study
    out = tmp_path / "study.png"
    plot_study(study_curves(cfg, "k_g", [0.1, 1, 10]), out, title="k_g")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(AntidError, match="k_g, J_m"):
        drive_study(cfg, "k_x", [1])
    with pytest.raises(AntidError, match="positive"):
        drive_study(cfg, "k_g", [0.0])
