"""Magic Formula 5.2 / PAC2002 and 6.1/6.2 .tir files: FITTYP, the 5.2 key set, and agreement with
an independent evaluation of the published equations (to 1e-9 relative).

The oracle below is written from the book's equation lists, directly on the raw ``{KEY: value}``
of the file (it does not use MagicFormulaTireParams, MF52_FIXED or the reader's defaults):
MF 6.1 from Pacejka, Tyre and Vehicle Dynamics, 3rd ed. (2012), eq. (4.E19)-(4.E47) in pure side
slip; MF 5.2 from the 2nd ed. (2006), eq. (4.E19)-(4.E49), as in the PAC2002 documentation
(``gamma_y = gamma LGAY``, ``S_Hy`` with ``PHY3``, ``M_z0 = -t F_y0 + M_zr``). Both read the book
the same way, so the test checks the implementation (keys, defaults, version switches, backends),
not the reading of the book.
"""

import json
import math
from pathlib import Path

import casadi as ca
import pytest

from sharedsteer.cli.main import main
from sharedsteer.errors import InputError
from sharedsteer.models.tires_mf import mf_aligning_moment, mf_slip_grid
from sharedsteer.params import as_kernel
from sharedsteer.rackforce.tir import (
    parse_tir, read_tir, read_tir_params, shipped_tire_path, tir_fittyp, tir_to_params, tir_to_params_info,
    tir_version,
)

DATA = Path(__file__).parent / "data"
MF52 = DATA / "tvd_mf52.tir"
PAC2002 = DATA / "pac2002_tvd.tir"
TVD61 = shipped_tire_path("tvd_205_60R15")


def raw(path) -> dict[str, float | str]:
    """Every KEY = value of the file, sections flattened (keys are unique across sections here)."""
    out = {}
    for sec in read_tir(path).values().values():
        out.update({k.upper(): v for k, v in sec.items()})
    return out


def _sgn(x):
    return float(x > 0) - float(x < 0)


def oracle(t: dict, alpha: float, fz: float, gamma: float) -> tuple[float, float]:
    """(F_y0, M_z0) of pure side slip by the book, from raw .tir values."""
    v = lambda k, d=0.0: float(t.get(k, d))  # noqa: E731  absent coefficient: 0; scales: pass 1
    fittyp = t.get("FITTYP")
    mf52 = fittyp in (6.0, 21.0) or (fittyp is None and str(t.get("PROPERTY_FILE_FORMAT", "")).upper() == "PAC2002")
    r0, fz0n = v("UNLOADED_RADIUS"), v("FNOMIN")
    LFZO, LCY, LMUY, LEY, LKY, LHY, LVY = (v(k, 1.0) for k in ("LFZO", "LCY", "LMUY", "LEY", "LKY", "LHY", "LVY"))
    LTR, LRES = v("LTR", 1.0), v("LRES", 1.0)
    fz0 = fz0n * LFZO
    dfz = (fz - fz0) / fz0
    ta = math.tan(alpha)

    def mf_curve(b, c, d, e, x):
        return d * math.sin(c * math.atan(b * x - e * (b * x - math.atan(b * x))))

    if mf52:
        gy, gz = gamma * v("LGAY", 1.0), gamma * v("LGAZ", 1.0)

        def lateral(gy):
            cy = v("PCY1") * LCY
            dy = (v("PDY1") + v("PDY2") * dfz) * (1 - v("PDY3") * gy ** 2) * LMUY * fz
            ky = v("PKY1") * fz0 * math.sin(2 * math.atan(fz / (v("PKY2") * fz0))) * (1 - v("PKY3") * abs(gy)) * LKY
            shy = (v("PHY1") + v("PHY2") * dfz) * LHY + v("PHY3") * gy
            svy = fz * (v("PVY1") + v("PVY2") * dfz + (v("PVY3") + v("PVY4") * dfz) * gy) * LVY * LMUY
            ay = ta + shy
            ey = min((v("PEY1") + v("PEY2") * dfz) * (1 - (v("PEY3") + v("PEY4") * gy) * _sgn(ay)) * LEY, 1.0)
            by = ky / (cy * dy)
            return mf_curve(by, cy, dy, ey, ay) + svy, ky, shy, svy, by, cy

        fy, ky, shy, svy, by, cy = lateral(gy)
        fy_t = fy
        sht = v("QHZ1") + v("QHZ2") * dfz + (v("QHZ3") + v("QHZ4") * dfz) * gz
        bt = (v("QBZ1") + v("QBZ2") * dfz + v("QBZ3") * dfz ** 2) * (1 + v("QBZ4") * gz + v("QBZ5") * abs(gz)) * LKY / LMUY
        dt = fz * (v("QDZ1") + v("QDZ2") * dfz) * (1 + v("QDZ3") * gz + v("QDZ4") * gz ** 2) * r0 / fz0 * LTR
        e0, e1 = v("QEZ1") + v("QEZ2") * dfz + v("QEZ3") * dfz ** 2, v("QEZ4") + v("QEZ5") * gz
        dr = fz * ((v("QDZ6") + v("QDZ7") * dfz) * LRES + (v("QDZ8") + v("QDZ9") * dfz) * gz) * r0 * LMUY
    else:
        dpi = (v("INFLPRES") - v("NOMPRES")) / v("NOMPRES")
        LKYC, LKZC = v("LKYC", 1.0), v("LKZC", 1.0)

        def lateral(gs):
            cy = v("PCY1") * LCY
            mu = ((v("PDY1") + v("PDY2") * dfz) * (1 + v("PPY3") * dpi + v("PPY4") * dpi ** 2)
                  * (1 - v("PDY3") * gs ** 2) * LMUY)
            dy = mu * fz
            ky = (v("PKY1") * fz0 * (1 + v("PPY1") * dpi) * (1 - v("PKY3") * abs(gs))
                  * math.sin(v("PKY4") * math.atan(fz / fz0 / ((v("PKY2") + v("PKY5") * gs ** 2) * (1 + v("PPY2") * dpi))))
                  * LKY)
            kyg0 = fz * (v("PKY6") + v("PKY7") * dfz) * (1 + v("PPY5") * dpi) * LKYC
            svyg = fz * (v("PVY3") + v("PVY4") * dfz) * gs * LKYC * LMUY
            svy = fz * (v("PVY1") + v("PVY2") * dfz) * LVY * LMUY + svyg
            shy = (v("PHY1") + v("PHY2") * dfz) * LHY + (kyg0 * gs - svyg) / ky
            ay = ta + shy
            ey = min((v("PEY1") + v("PEY2") * dfz) * (1 + v("PEY5") * gs ** 2 - (v("PEY3") + v("PEY4") * gs) * _sgn(ay))
                     * LEY, 1.0)
            by = ky / (cy * dy)
            return mf_curve(by, cy, dy, ey, ay) + svy, ky, shy, svy, by, cy

        gs = math.sin(gamma)
        fy, ky, shy, svy, by, cy = lateral(gs)
        fy_t = lateral(0.0)[0]  # F'_y0: the trail multiplies the force at zero inclination
        gz = gs
        sht = v("QHZ1") + v("QHZ2") * dfz + (v("QHZ3") + v("QHZ4") * dfz) * gs
        bt = (v("QBZ1") + v("QBZ2") * dfz + v("QBZ3") * dfz ** 2) * (1 + v("QBZ4") * gs + v("QBZ5") * abs(gs)) * LKY / LMUY
        dt = (fz * (r0 / fz0) * (v("QDZ1") + v("QDZ2") * dfz) * (1 - v("PPZ1") * dpi) * LTR
              * (1 + v("QDZ3") * abs(gs) + v("QDZ4") * gs ** 2))
        e0, e1 = v("QEZ1") + v("QEZ2") * dfz + v("QEZ3") * dfz ** 2, v("QEZ4") + v("QEZ5") * gs
        dr = fz * r0 * ((v("QDZ6") + v("QDZ7") * dfz) * LRES
                        + ((v("QDZ8") + v("QDZ9") * dfz) * (1 + v("PPZ2") * dpi)
                           + (v("QDZ10") + v("QDZ11") * dfz) * abs(gs)) * gs * LKZC) * LMUY
    ct = v("QCZ1")
    at = ta + sht
    et = min(e0 * (1 + e1 * (2 / math.pi) * math.atan(bt * ct * at)), 1.0)
    trail = dt * math.cos(ct * math.atan(bt * at - et * (bt * at - math.atan(bt * at)))) * math.cos(alpha)
    br = v("QBZ9") * LKY / LMUY + v("QBZ10") * by * cy
    ar = ta + shy + svy / ky
    mzr = dr * math.cos(math.atan(br * ar)) * math.cos(alpha)
    return fy, -trail * fy_t + mzr


def _modified_61(tmp_path) -> Path:
    """The book's 6.1 set with pressure, load scale and friction scale away from nominal."""
    text = TVD61.read_text()
    for old, new in (("INFLPRES                = 220000.0", "INFLPRES                = 250000.0"),
                     ("LFZO                    = 1.0", "LFZO                    = 0.9"),
                     ("LMUY                    = 1.0", "LMUY                    = 0.95"),
                     ("PDY3                    = 0.0", "PDY3                    = -2.5"),
                     ("FITTYP                  = 61.0", "FITTYP                  = 62.0")):
        assert old in text
        text = text.replace(old, new)
    p = tmp_path / "tvd_62_modified.tir"
    p.write_text(text)
    return p


ALPHAS = [-0.5, -0.2, -0.08, -0.03, -0.005, 0.0, 0.004, 0.02, 0.06, 0.15, 0.35, 0.7]
LOADS = [800.0, 2500.0, 4000.0, 6500.0]
GAMMAS = [-0.08, 0.0, 0.03, 0.1]


@pytest.mark.parametrize("which", ["tvd61", "modified62", "mf52", "pac2002"])
def test_grid_equals_the_published_equations(which, tmp_path):
    path = {"tvd61": TVD61, "mf52": MF52, "pac2002": PAC2002}.get(which) or _modified_61(tmp_path)
    params = read_tir_params(path)
    grid = mf_slip_grid(params, ALPHAS, LOADS, GAMMAS)
    t = raw(path)
    worst = 0.0
    for a, fz, g, fy, mz in zip(*(grid[k].tolist() for k in ("alpha", "fz", "inclination", "fy", "mz"))):
        fy_o, mz_o = oracle(t, a, fz, g)
        for got, want in ((fy, fy_o), (mz, mz_o)):
            worst = max(worst, abs(got - want) / max(abs(want), 1e-6))
    assert worst <= 1e-9, f"{which}: worst relative error {worst:.3g}"
    assert len(grid["fy"]) == len(ALPHAS) * len(LOADS) * len(GAMMAS)


def test_inclination_terms_of_the_two_versions_differ():
    # the same coefficients read as 5.2 and as 6.1 agree without inclination and differ with it,
    # so a wrong version switch could not pass the oracle test above
    p52 = read_tir_params(MF52)
    text = MF52.read_text().replace("FITTYP                  = 6 ", "FITTYP                  = 61")
    text += "[EXTRA]\nPKY4 = 2.0\nPKY6 = 0.0\nPKY7 = 0.0\nQ_FZ2 = 0.0\nQ_RA1 = 0.671\nQ_RA2 = 0.733\n"
    p61 = tir_to_params(parse_tir(text, "as61.tir"))
    k52, k61 = as_kernel(p52), as_kernel(p61)
    assert mf_aligning_moment(0.05, 3000.0, 0.0, k52) == pytest.approx(mf_aligning_moment(0.05, 3000.0, 0.0, k61),
                                                                        rel=1e-13)
    assert abs(mf_aligning_moment(0.05, 3000.0, 0.06, k52)[3] - mf_aligning_moment(0.05, 3000.0, 0.06, k61)[3]) > 5.0


def test_backends_agree_on_a_52_file():
    k = as_kernel(read_tir_params(PAC2002))
    a = ca.SX.sym("a")
    sym = ca.Function("mz", [a], [ca.vertcat(*mf_aligning_moment.symbolic(a, 3500.0, 0.04, k))])
    for alpha in (-0.1, 0.02, 0.3):
        plain = mf_aligning_moment(alpha, 3500.0, 0.04, k)
        assert mf_aligning_moment.numeric(alpha, 3500.0, 0.04, k) == pytest.approx(plain, rel=1e-14)
        assert [float(x) for x in sym(alpha).full().ravel()] == pytest.approx(plain, rel=1e-12)


def test_fittyp_read_and_checked():
    assert tir_version(read_tir(TVD61)) == "6.1" and tir_fittyp(read_tir(TVD61)) == 61.0
    assert tir_version(read_tir(MF52)) == "5.2"
    assert tir_fittyp(read_tir(PAC2002)) == 6.0  # PAC2002 without FITTYP
    assert read_tir_params(MF52).fittyp == 6.0
    p, defaulted = tir_to_params_info(read_tir(PAC2002))
    assert p.inflpres == 200000.0 and p.nompres == 220000.0  # PAC2002's IP / IP_NOM
    assert p.pky4 == 2.0 and p.pky6 == 0.0 and p.lgay == 0.8 and p.lfzo == 0.9
    assert set(defaulted) >= {"Q_FZ2", "Q_RA1", "Q_RA2"}
    base = MF52.read_text()
    with pytest.raises(InputError, match=r"FITTYP = 52 .*accepted: 6 \(MF 5.2\), 21 \(MF 5.2\), 61 \(MF 6.1\)"):
        tir_to_params(parse_tir(base.replace("FITTYP                  = 6 ", "FITTYP = 52"), "x.tir"))
    with pytest.raises(InputError, match="FITTYP must be a number"):
        tir_to_params(parse_tir(base.replace("FITTYP                  = 6 ", "FITTYP = 'MF52'"), "x.tir"))
    # a 5.2 file lacking one of its own keys names it (and its version); 6.1-only keys are not asked for
    broken = "\n".join(line for line in base.splitlines() if not line.startswith("PHY1 "))
    with pytest.raises(InputError, match=r"MF 5\.2, FITTYP 6\) is missing required key\(s\): \[LATERAL_COEFFICIENTS\] PHY1;"):
        tir_to_params(parse_tir(broken, "broken52.tir"))
    # the same file read as 6.1 is missing the 6.1 keys, as every 5.2 file was before
    as61 = base.replace("FITTYP                  = 6 ", "FITTYP = 61")
    with pytest.raises(InputError, match=r"Q_RA1.*PKY4.*PKY6.*PKY7"):
        tir_to_params(parse_tir(as61, "as61.tir"))


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_tire_grid_json(capsys):
    rc, out, err = run(capsys, "model", "tire", "--tir", str(PAC2002), "--alpha=-0.2:0.2:5", "--fz", "2000,4000",
                       "--inclination", "0,0.05", "--json")
    assert rc == 0 and err == ""
    d = json.loads(out)
    assert d["mf_version"] == "5.2" and d["fittyp"] == 6.0 and len(d["fy"]) == 5 * 2 * 2
    assert d["alpha"][:5] == pytest.approx([-0.2, -0.1, 0.0, 0.1, 0.2]) and d["inclination"][5] == 0.05
    t = raw(PAC2002)
    for a, fz, g, fy, mz in zip(d["alpha"], d["fz"], d["inclination"], d["fy"], d["mz"]):
        fy_o, mz_o = oracle(t, a, fz, g)
        assert fy == pytest.approx(fy_o, rel=1e-9) and mz == pytest.approx(mz_o, rel=1e-9, abs=1e-9)
    assert d["params"]["lgay"]["value"] == 0.8 and d["units"]["mz"] == "N m"
    assert "Q_RA1" in d["defaulted_keys"]
    # defaults: the file's nominal load and a 13-point slip sweep; text output has a row per point
    rc, out, _ = run(capsys, "model", "tire", "--tir", "tvd_205_60R15")
    assert rc == 0 and "MF 6.1" in out and len(out.strip().splitlines()) == 2 + 13


@pytest.mark.parametrize("argv,words", [
    (["--tir", str(MF52), "--model", "brush"], "--model does not apply with --tir"),
    (["--tir", str(MF52), "--alpha", "0:1:x"], "COUNT must be a whole number"),
    (["--tir", str(MF52), "--alpha", "0.1,abc"], "--alpha takes a number"),
    (["--tir", str(MF52), "--alpha", "2.0"], "|alpha| < pi/2"),
    (["--tir", str(MF52), "--fz=-5"], "--fz must be >= 0"),
    (["--tir", "/nonexistent.tir"], "does not exist"),
    (["--model", "brush", "--fz", "100", "--alpha", "0,0.1"], "a grid needs --tir"),
    (["--model", "brush", "--fz", "100", "--alpha", "0.1", "--inclination", "0.1"], "--inclination needs --tir"),
    (["--fz", "100", "--alpha", "0.1"], "needs --model"),
])
def test_cli_tire_errors(capsys, argv, words):
    rc, out, err = run(capsys, "model", "tire", *argv)
    assert rc == 2 and words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
