"""Reproduce Tanygin & Williams (1997): cases 1-4 and 7 (Tables 3-5) and Figs. 1, 3-5.

Every case flies one of the paper's maneuvers from rest on the nominal plant (Table 2) with the
50 Hz gyro and estimates with the core's batch LSE; nothing here integrates or estimates on its
own. "d" cases are noise-free; "n" cases add the gyro's 0.1 deg/s white noise, drawn for noise
seed i from ``np.random.default_rng(i)``, i = 0..N-1 (one generator per body of a batch). The
paper shows one noise realisation; the noise cases here are reported as the median and the
10th-90th percentiles over the N seeds.

Errors are the paper's relative parameter errors, eps = |theta - theta_hat| / |theta| x 100 %,
over the six inertia entries (eps(I)) and the three c.m. coordinates (eps(R)).

A bias-compensated LSE (the core's errors-in-variables correction with the known noise SD, not
in the paper) is run on cases 4n, 7n, 3n and 1n over the same seeds, and cases 1n, 3n, 4n and
7n are set beside the information limit: the Cramér–Rao bounds of their data and the
output-error maximum-likelihood estimate (`core.information`, `core.ml`).

The library behind ``massprops reproduce`` (``massprops.commands.reproduce``; run
``massprops reproduce --help``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from massprops_env.core.estimation.lse import (
    COND_CAP,
    Estimate,
    EstimatorBatch,
    EstimatorSpec,
    estimate_batch,
    solve_sqrt_information,
)
from massprops_env.core.estimation.metrics import relative_error
from massprops_env.core.estimation.ml import estimate as ml_estimate
from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.fisher import cramer_rao
from massprops_env.core.information.posterior import posterior
from massprops_env.core.physics.dynamics import kinetic_energy
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.params import PARAMETER_NAMES, MassProperties
from massprops_env.core.physics.safer import COMMAND_NAMES, SaferModel, table1_comparison
from massprops_env.core.physics.simulate import Record, simulate_maneuver
from massprops_env.core.world.calibration import Priors

MODEL = SaferModel()
"""Jets, gyro (50 Hz, 0.1 deg/s) and the nominal plant of Tables 1-2."""

DEFAULT_SEEDS = 200

# ----------------------------------------------------------------------------------------------
# The cases and the paper's numbers
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One of the paper's estimation cases (its "d" and "n" variants share it).

    Attributes:
        number: the paper's case number.
        maneuver: key of `MANEUVERS`.
        data: what data and model the case uses, for the table.
        spec: what is estimated (the c.m. too in case 7; I23 known in case 3).
        coast_only: Phi keeps only the rows from the end of the last firing on (the running
            sums behind y still cover every interval).
    """

    number: str
    maneuver: str
    data: str
    spec: EstimatorSpec
    coast_only: bool = False


CASES = (
    Case("1", "single", "single spin-up, all data", EstimatorSpec()),
    Case("2", "single", "single spin-up, coast only", EstimatorSpec(), coast_only=True),
    Case("3", "single", "coast only, I23 known", EstimatorSpec(known=("I23",)), coast_only=True),
    Case("4", "triple", "triple spin-up, all data", EstimatorSpec()),
    Case("7", "thrusting", "thrusting, inertia + c.m.", EstimatorSpec(estimate_com=True)),
)
CASE_NAMES = tuple(f"{case.number}{v}" for case in CASES for v in "dn")
BIAS_CASES = ("4n", "7n", "3n", "1n")
"""Noise cases re-estimated with the bias-compensated LSE (3n among them: its plain error, 4x
the paper's one realisation, is the noise bias)."""
INFORMATION_CASES = ("1n", "3n", "4n", "7n")
"""Noise cases set beside their Cramér–Rao bounds and the output-error ML estimate."""


def case_of(number: str) -> Case:
    """The paper's case ``number`` ("1".."4", "7")."""
    return next(case for case in CASES if case.number == number)


FIGURE_CASES = {"single": "1", "triple": "4", "thrusting": "7"}
"""The case whose estimator draws each maneuver's cond(Phi) curve (Figs. 3-5)."""


@dataclass(frozen=True)
class PaperCase:
    """One case as the paper reports it (Tables 3-5 and the text).

    Attributes:
        eps_I: eps(I), %.
        eps_R: eps(R), % (case 7 only).
        cond: cond(Phi) as the text prints it (none for cases 4 and 7).
        sd_I: SDs of [I11 I22 I33 I12 I13 I23], kg m^2; None for a cell the OCR lost.
        sd_R_cm: SDs of [Rx Ry Rz], cm.
    """

    eps_I: float
    eps_R: float | None = None
    cond: str | None = None
    sd_I: tuple[float | None, ...] | None = None
    sd_R_cm: tuple[float, float, float] | None = None


# SDs read off the OCR'd Tables 3-5 (symmetric 3x3 SD matrices; each reading was checked by its
# symmetric repeats). Table 4's cells are garbled: 4n's first column survives in the estimate
# column, 4d's SD of I11 is lost. Table 5's c.m. SDs carry the same x10^-2 m as the estimates.
PAPER = {
    "1d": PaperCase(0.3, None, "~6000", (0.0504, 0.0715, 0.1093, 0.0404, 0.0374, 0.0061)),
    "1n": PaperCase(32.1, None, "112.04", (0.8986, 1.2131, 2.3871, 0.6728, 0.9300, 0.8250)),
    "2d": PaperCase(3623.2, None, "88e6", (545.1, 775.5, 1177.2, 440.0, 402.1, 69.1)),
    "2n": PaperCase(28.2, None, "112.16", (0.9951, 1.4309, 2.1624, 0.8160, 0.7441, 0.1296)),
    "3d": PaperCase(0.3, None, "25.75", (0.3e-4, 0.5e-4, 0.8e-4, 0.2e-4, 0.4e-4, 0.0)),
    "3n": PaperCase(0.4, None, "26.05", (0.0664, 0.0998, 0.1784, 0.0416, 0.0751, 0.0)),
    "4d": PaperCase(0.04, None, None, (None, 0.0150, 0.0154, 0.0155, 0.0442, 0.0258)),
    "4n": PaperCase(0.7, None, None, (0.5414, 0.5219, 0.3053, 0.3252, 0.6978, 0.2001)),
    "7d": PaperCase(
        0.1, 0.04, None, (0.0218, 0.0236, 0.0109, 0.0022, 0.0033, 0.0012), (0.005, 0.019, 0.020)
    ),
    "7n": PaperCase(
        2.6, 2.0, None, (0.6309, 0.6616, 0.3388, 0.0843, 0.1070, 0.1833), (0.40, 0.90, 1.82)
    ),
}
PAPER_SINGULAR_VALUES_2D = "{0.32 0.30 0.26 0.23 0.16 0}"
"""Singular values of case 2d's regressor in the paper (its text, after Table 3)."""


# ----------------------------------------------------------------------------------------------
# Estimation (all through the core)
# ----------------------------------------------------------------------------------------------


def _bias_spec(spec: EstimatorSpec) -> EstimatorSpec:
    """``spec`` with the bias compensation for the model's gyro noise."""
    return dataclasses.replace(spec, compensate_bias=True, noise_sd=MODEL.gyro.noise_sd)


def _inputs(case: Case, spec: EstimatorSpec, record: Record):
    """(moment, force, in_window, known_values) for the estimator, per body.

    Moments are about the c.m. (N m) for the inertia-only model and about the body origin for
    the full model; known values are the true plants' (kg m^2).
    """
    batch, k = record.moment_cm.shape[:2]
    moment = record.moment_origin if spec.estimate_com else record.moment_cm
    window = np.ones((batch, k), dtype=bool)
    if case.coast_only:
        coast_start, _ = MANEUVERS[case.maneuver].coast_windows()
        window[:] = record.t[1:] >= coast_start
    known = np.array(
        [[plant.theta[spec.names.index(name)] for name in spec.known] for plant in record.plants]
    ).reshape(batch, len(spec.known))
    return moment, record.force, window, known


def estimate_case(case: Case, record: Record, spec: EstimatorSpec | None = None) -> Estimate:
    """Batch LSE of every body in ``record`` for ``case`` (``spec`` overrides ``case.spec``)."""
    spec = spec or case.spec
    moment, force, window, known = _inputs(case, spec, record)
    return estimate_batch(
        spec, record.dt, record.measured, moment, force, in_window=window, known_values=known
    )


def _errors(
    estimate: Estimate, plants: Sequence[MassProperties]
) -> tuple[np.ndarray, np.ndarray | None]:
    """eps(I) and eps(R) per body, % (eps(R) None without the c.m. in the model)."""
    truth = np.array([plant.theta for plant in plants])
    eps_i = relative_error(estimate.theta[:, :6], truth[:, :6])
    if estimate.theta.shape[1] == 6:
        return eps_i, None
    eps_r = relative_error(estimate.theta[:, 6:], truth[:, 6:])
    return eps_i, eps_r


def _spread(values: np.ndarray, key: str) -> dict[str, float]:
    """{key_median, key_p10, key_p90} of per-seed values."""
    p10, median, p90 = np.percentile(values, [10, 50, 90])
    return {f"{key}_median": float(median), f"{key}_p10": float(p10), f"{key}_p90": float(p90)}


def _sd_entries(sd: np.ndarray) -> dict[str, list[float] | None]:
    """SDs of one body (or per-parameter medians) split into inertia (kg m^2) and c.m. (cm)."""
    return {
        "sd_I": [float(x) for x in sd[:6]],
        "sd_R_cm": [float(x) * 100.0 for x in sd[6:]] if sd.size > 6 else None,
    }


def summarise_noise_free(estimate: Estimate, plants: Sequence[MassProperties]) -> dict:
    """JSON-ready summary of a single noise-free body: eps (%), cond, rank, SDs."""
    eps_i, eps_r = _errors(estimate, plants)
    sv = estimate.singular_values[0]
    return {
        "eps_I": float(eps_i[0]),
        "eps_R": None if eps_r is None else float(eps_r[0]),
        "cond": float(estimate.cond[0]),
        "rank_deficient": bool(estimate.rank_deficient[0]),
        "singular_values": [float(x) for x in sv],
        "smallest_singular_value_ratio": float(sv[-1] / sv[0]),
        **_sd_entries(estimate.sd[0]),
    }


def summarise_noisy(estimate: Estimate, plants: Sequence[MassProperties]) -> dict:
    """JSON-ready summary over noise seeds: median and p10/p90 of eps (%) and cond, median SDs."""
    eps_i, eps_r = _errors(estimate, plants)
    summary: dict = {**_spread(eps_i, "eps_I")}
    if eps_r is None:
        summary.update(eps_R_median=None, eps_R_p10=None, eps_R_p90=None)
    else:
        summary.update(_spread(eps_r, "eps_R"))
    summary.update(_spread(estimate.cond, "cond"))
    summary.update(
        n_seeds=len(plants),
        rank_deficient_fraction=float(np.mean(estimate.rank_deficient)),
        **{
            f"{key}_median": value
            for key, value in _sd_entries(np.median(estimate.sd, axis=0)).items()
        },
    )
    return summary


def simulate_records(n_seeds: int, first_seed: int = 0) -> dict[str, dict[str, Record]]:
    """Noise-free (one body) and noisy (``n_seeds`` bodies, noise seeds ``first_seed`` ...)
    records of each maneuver used."""
    records: dict[str, dict[str, Record]] = {}
    for name in dict.fromkeys(case.maneuver for case in CASES):
        records[name] = simulate_maneuver_records(name, n_seeds, first_seed)
    return records


def simulate_maneuver_records(name: str, n_seeds: int, first_seed: int = 0) -> dict[str, Record]:
    """One maneuver's records (see `simulate_records`)."""
    nominal = MODEL.nominal
    rngs = [np.random.default_rng(seed) for seed in range(first_seed, first_seed + n_seeds)]
    return {
        "d": simulate_maneuver(MANEUVERS[name], nominal, model=MODEL),
        "n": simulate_maneuver(MANEUVERS[name], [nominal] * n_seeds, rngs, model=MODEL),
    }


FLIGHT_MANEUVERS = ("triple", "thrusting")
"""The maneuvers whose flight-world bounds the reproduction tabulates (nominal plant, c.m.
known)."""
FLIGHT_PRIORS = ("flight", "gyro perfect", "jets perfect")
"""The flight world's priors (the ``flight`` preset's error bounds as Gaussian priors), and the
same with the gyro's scale and alignment known exactly, or the jets' thrust and alignment."""
REPRODUCTION_STEPS = (
    len({case.maneuver for case in CASES})
    + len(CASES)
    + len(INFORMATION_CASES)
    + len(FLIGHT_MANEUVERS)
)
"""The units of work `run_reproduction` reports: each maneuver flown, each case estimated,
each information case bounded, each flight-world maneuver bounded."""


def flight_priors() -> dict[str, Priors]:
    """`FLIGHT_PRIORS` as the core's `Priors`, from the ``flight`` preset's bounds."""
    from massprops_env.config import EnvConfig, error_preset

    flight = Priors.from_sources(EnvConfig(**error_preset("flight")).error_sources())
    return {
        "flight": flight,
        "gyro perfect": dataclasses.replace(flight, gyro_scale_error=0.0, gyro_misalignment=0.0),
        "jets perfect": dataclasses.replace(flight, thrust_error=0.0, jet_misalignment=0.0),
    }


def flight_world_data(name: str) -> GyroData:
    """Maneuver ``name`` flown on the nominal plant from rest as `GyroData` (c.m. known, 0.1
    deg/s gyro noise): the data of the flight-world bounds."""
    record = simulate_maneuver(MANEUVERS[name], MODEL.nominal, model=MODEL)
    return GyroData.from_record(record, MODEL.gyro.noise_sd, model=MODEL)


def calibrated_at_nominal(priors: Priors, data: GyroData) -> tuple[OutputErrorModel, np.ndarray]:
    """The calibrated output-error model of ``data`` under ``priors`` and its parameters at
    the nominal plant and calibration (1, n_params)."""
    model = OutputErrorModel.calibrated(priors, data.jets.jet_names)
    theta = np.zeros((1, model.n_params))
    theta[0, :6] = MODEL.nominal.theta[:6]
    return model, theta


def flight_world_bounds(name: str) -> dict:
    """The flight world's posterior (Van Trees) bounds of maneuver ``name`` flown on the
    nominal plant from rest (c.m. known, 0.1 deg/s gyro noise): beside the clean Cramér–Rao
    bound, posterior_I, posterior_shape and posterior_Iinv_m (percent) under each of
    `FLIGHT_PRIORS`, and the jet-seconds the maneuver fires (the more distinct jets share the
    impulse, the more of the thrust prior averages out)."""
    data = flight_world_data(name)
    theta_clean = np.array([MODEL.nominal.theta[:6]])
    out = {
        "crlb_I": float(cramer_rao(OutputErrorModel(), data, theta_clean).crlb_I[0]),
        "jets_fired": int(data.jets.fired[0].sum()),
    }
    for label, priors in flight_priors().items():
        model, theta = calibrated_at_nominal(priors, data)
        bounds = posterior(model, data, theta, priors)
        out[label] = {
            "posterior_I": float(bounds.posterior_I[0]),
            "posterior_shape": float(bounds.posterior_shape[0]),
            "posterior_Iinv_m": float(bounds.posterior_Iinv_m[0]),
        }
    return out


def run_reproduction(
    n_seeds: int = DEFAULT_SEEDS,
    first_seed: int = 0,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict:
    """Every case, the bias-compensated section and Table 1's comparison, JSON-ready.

    Args:
        n_seeds: noise seeds of every noise case.
        first_seed: the first of them (seeds ``first_seed`` .. ``first_seed + n_seeds - 1``).
        progress: called as ``progress(done, total, label)`` at the start and after each
            maneuver flown, case estimated and information case bounded
            (`REPRODUCTION_STEPS` in all).

    Returns:
        {"cases": {"1d": {eps_I, eps_R, cond, ...}, "1n": {eps_I_median, eps_I_p10, eps_I_p90,
        eps_R_median, cond_median, n_seeds, ...}, ... all of `CASE_NAMES`},
        "bias_compensated": {each of `BIAS_CASES`: the noise keys, ratios, trusted, ...},
        "information": {each of `INFORMATION_CASES`: `_information_summary`},
        "flight": {each of `FLIGHT_MANEUVERS`: `flight_world_bounds`},
        "table1": the rows of `table1_comparison`}: eps in %, SDs in kg m^2 (sd_I) and cm
        (sd_R_cm), None where a quantity does not apply; no NaN or inf anywhere.
    """
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be at least 1, got {n_seeds}")
    if first_seed < 0:
        raise ValueError(f"first_seed must be non-negative, got {first_seed}")
    done = 0

    def step(label: str) -> None:
        nonlocal done
        done += 1 if label else 0
        if progress is not None:
            progress(done, REPRODUCTION_STEPS, label)

    step("")
    records: dict[str, dict[str, Record]] = {}
    for name in dict.fromkeys(case.maneuver for case in CASES):
        records[name] = simulate_maneuver_records(name, n_seeds, first_seed)
        step(f"{name} maneuver flown")
    cases: dict[str, dict] = {}
    bias: dict[str, dict] = {}
    for case in CASES:
        clean, noisy = records[case.maneuver]["d"], records[case.maneuver]["n"]
        cases[f"{case.number}d"] = summarise_noise_free(estimate_case(case, clean), clean.plants)
        plain = estimate_case(case, noisy)
        cases[f"{case.number}n"] = summarise_noisy(plain, noisy.plants)
        if f"{case.number}n" in BIAS_CASES:
            spec = _bias_spec(case.spec)
            compensated = estimate_case(case, noisy, spec)
            bias[f"{case.number}n"] = _summarise_bias(plain, compensated, noisy.plants, spec)
        step(f"case {case.number}")
    information = {}
    for case in CASES:
        if f"{case.number}n" in INFORMATION_CASES:
            information[f"{case.number}n"] = _information_summary(case, records[case.maneuver])
            step(f"case {case.number}n: Cramér–Rao bound and ML")
    flight = {}
    for name in FLIGHT_MANEUVERS:
        flight[name] = flight_world_bounds(name)
        step(f"{name}: flight-world bounds")
    return {
        "cases": {name: cases[name] for name in CASE_NAMES},
        "bias_compensated": {name: bias[name] for name in BIAS_CASES},
        "information": {name: information[name] for name in INFORMATION_CASES},
        "flight": flight,
        "table1": table1_comparison(MODEL),
    }


def _summarise_bias(
    plain: Estimate, compensated: Estimate, plants: Sequence[MassProperties], spec: EstimatorSpec
) -> dict:
    """The compensated estimate's noise summary, plus plain/compensated ratios of median eps."""
    summary = summarise_noisy(compensated, plants)
    plain_summary = summarise_noisy(plain, plants)
    fraction = float(np.mean(compensated.compensated))
    summary.update(
        eps_I_plain_median=plain_summary["eps_I_median"],
        eps_R_plain_median=plain_summary["eps_R_median"],
        ratio_eps_I=plain_summary["eps_I_median"] / summary["eps_I_median"],
        ratio_eps_R=(
            None
            if summary["eps_R_median"] is None
            else plain_summary["eps_R_median"] / summary["eps_R_median"]
        ),
        compensated_fraction=fraction,
        trusted=fraction == 1.0,
        information_retained_median=float(np.median(compensated.information_retained)),
        trust_threshold=spec.trust_threshold,
    )
    return summary


def output_error_model(case: Case) -> OutputErrorModel:
    """The ML model of a case: its parameters and known elements; a coast-only case fits the
    coast alone, from unknown rates at its start."""
    if not case.coast_only:
        return OutputErrorModel(estimate_com=case.spec.estimate_com, known=case.spec.known)
    coast_start, _ = MANEUVERS[case.maneuver].coast_windows()
    return OutputErrorModel(
        estimate_com=case.spec.estimate_com,
        known=case.spec.known,
        estimate_initial_rate=True,
        first_sample=round(coast_start / MODEL.gyro.dt),
    )


def _information_summary(case: Case, pair: dict[str, Record]) -> dict:
    """The case's Cramér–Rao bounds (the truth's, from the noise-free record: they do not
    depend on the noise draw) and the median and RMS eps of LSE, bias-compensated LSE and ML
    over the noisy records' seeds."""
    clean, noisy = pair["d"], pair["n"]
    model = output_error_model(case)
    _, _, window, known = _inputs(case, case.spec, noisy)
    data = GyroData.from_record(noisy, MODEL.gyro.noise_sd)
    truth = np.array(
        [p.theta[: model.n_params - 3 * model.estimate_initial_rate] for p in noisy.plants]
    )
    if model.estimate_initial_rate:
        truth = np.hstack([truth, noisy.true_rates[:, model.first_sample]])
    bounds = cramer_rao(model, GyroData.from_record(clean, MODEL.gyro.noise_sd), truth[:1])
    fit = ml_estimate(model, data, known_values=known, in_window=window)
    summary: dict = {"crlb_I": float(bounds.crlb_I[0])}
    summary["crlb_R"] = None if bounds.crlb_R is None else float(bounds.crlb_R[0])
    estimates = {
        "lse": estimate_case(case, noisy).theta,
        "bc": estimate_case(case, noisy, _bias_spec(case.spec)).theta,
        "ml": fit.theta,
    }
    for name, theta in estimates.items():
        eps_i = relative_error(theta[:, :6], truth[:, :6])
        summary[f"eps_I_{name}_median"] = float(np.median(eps_i))
        summary[f"eps_I_{name}_rms"] = float(np.sqrt(np.mean(eps_i**2)))
        if case.spec.estimate_com:
            eps_r = relative_error(theta[:, 6:9], truth[:, 6:9])
            summary[f"eps_R_{name}_median"] = float(np.median(eps_r))
            summary[f"eps_R_{name}_rms"] = float(np.sqrt(np.mean(eps_r**2)))
        else:
            summary[f"eps_R_{name}_median"] = summary[f"eps_R_{name}_rms"] = None
    summary["ml_converged_fraction"] = float(np.mean(fit.converged))
    summary["efficiency_I"] = summary["crlb_I"] / summary["eps_I_ml_rms"]
    summary["efficiency_R"] = (
        None if summary["crlb_R"] is None else summary["crlb_R"] / summary["eps_R_ml_rms"]
    )
    summary["bias_compensated_trusted"] = bool(
        estimate_case(case, noisy, _bias_spec(case.spec)).compensated.all()
    )
    return summary


# ----------------------------------------------------------------------------------------------
# The printed table
# ----------------------------------------------------------------------------------------------


def _num(x: float | None) -> str:
    """One of our numbers in about three significant digits, '–' for none."""
    if x is None:
        return "–"
    if x == 0:
        return "0"
    if abs(x) >= 1e5 or abs(x) < 1e-3:
        return f"{x:.2e}"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return np.format_float_positional(x, precision=3, unique=False, fractional=False, trim="-")


def _paper(x: float | str | None) -> str:
    """One of the paper's numbers as it prints it, '–' for none."""
    return "–" if x is None else str(x)


def _range(summary: dict, key: str) -> str:
    """'median [p10–p90]' of a noise summary, '–' for none."""
    if summary[f"{key}_median"] is None:
        return "–"
    low, high = _num(summary[f"{key}_p10"]), _num(summary[f"{key}_p90"])
    return f"{_num(summary[f'{key}_median'])} [{low}–{high}]"


def _grid(rows: list[list[str]], header_rows: int = 1) -> str:
    """Left-aligned monospace columns with a rule under the header rows."""
    widths = [max(len(cell) for cell in column) for column in zip(*rows, strict=True)]
    lines = [
        "  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip()
        for row in rows
    ]
    rule = "-" * max(len(line) for line in lines)
    return "\n".join([*lines[:header_rows], rule, *lines[header_rows:]])


def _vector(v: Sequence[float] | None) -> str:
    """A moment (N m) to four decimals, '–' for none."""
    return "–" if v is None else "(" + ", ".join(f"{round(x, 4) + 0.0:7.4f}" for x in v) + ")"


def _main_table(results: dict) -> str:
    rows = [
        ["case", "data", "eps(I) %", "", "eps(R) %", "", "cond(Phi)", ""],
        ["", "", "ours", "paper", "ours", "paper", "ours", "paper"],
    ]
    for case in CASES:
        for variant in "dn":
            name = f"{case.number}{variant}"
            ours, paper = results["cases"][name], PAPER[name]
            if variant == "d":
                eps_i, eps_r, cond = _num(ours["eps_I"]), _num(ours["eps_R"]), _num(ours["cond"])
                if ours["rank_deficient"]:
                    eps_i = "meaningless (rank-deficient)"
            else:
                eps_i, eps_r, cond = (_range(ours, key) for key in ("eps_I", "eps_R", "cond"))
            rows.append(
                [
                    name,
                    case.data if variant == "d" else "",
                    eps_i,
                    _paper(paper.eps_I),
                    eps_r,
                    _paper(paper.eps_R),
                    cond,
                    _paper(paper.cond),
                ]
            )
    return _grid(rows, header_rows=2)


def _rank_note(results: dict) -> str:
    d2 = results["cases"]["2d"]
    sv = np.array(d2["singular_values"])
    state = "rank-deficient" if d2["rank_deficient"] else "NOT rank-deficient (unexpected)"
    ours = " ".join(_num(x) for x in sv / sv[0])
    return (
        f"2d: Phi is {state}: smallest / largest singular value "
        f"{_num(d2['smallest_singular_value_ratio'])} (rank tolerance "
        f"{case_of('2').spec.rank_tol:g}).\n"
        f"    Singular values over the largest, ours: {{{ours}}};\n"
        f"    paper (absolute): {PAPER_SINGULAR_VALUES_2D}.\n"
        "    On a torque-free coast w stays on both the energy and the momentum ellipsoid, so\n"
        "    w^T (I^2 - (H^2 / 2T) I) w = 0 at every sample: a null vector of Phi. The estimate\n"
        "    comes from integration error alone and is meaningless (the paper's: 3623 %);\n"
        "    knowing I23 (case 3) removes the null direction."
    )


def _sd_table(results: dict) -> str:
    units = ("kg m^2",) * 6 + ("cm",) * 3
    names = [f"{n} {u}" for n, u in zip(PARAMETER_NAMES, units, strict=True)]
    rows = [["case", "", *names]]
    for name in CASE_NAMES:
        ours, paper = results["cases"][name], PAPER[name]
        known = case_of(name[0]).spec.known
        suffix, label = ("", "ours") if name.endswith("d") else ("_median", "ours (median)")
        sd_i, sd_r = ours[f"sd_I{suffix}"], ours[f"sd_R_cm{suffix}"]
        cells = [
            "known" if n in known else _num(x) for n, x in zip(PARAMETER_NAMES, sd_i, strict=False)
        ]
        rows.append([name, label, *cells, *(_num(x) for x in sd_r or [None] * 3)])
        if paper.sd_I is not None:
            cells = [_paper(x) for x in (*paper.sd_I, *(paper.sd_R_cm or [None] * 3))]
            rows.append(["", "paper", *cells])
    return _grid(rows)


def _bias_table(results: dict) -> str:
    rows = [
        ["case", "eps(I) %", "", "", "eps(R) %", "", "", "compensated"],
        ["", "plain", "compensated", "plain/comp", "plain", "compensated", "plain/comp", "seeds"],
    ]
    notes = []
    for name in BIAS_CASES:
        b, plain = results["bias_compensated"][name], results["cases"][name]
        seeds = f"{round(b['compensated_fraction'] * b['n_seeds'])}/{b['n_seeds']}"
        if b["compensated_fraction"] == 0.0:
            cells = ["untrusted", "–", _range(plain, "eps_R"), "–", "–"]
            notes.append(
                f"{name}: untrusted: noise supplies the excitation, plain LSE reported "
                f"(information retained:\n    median {_num(b['information_retained_median'])}"
                f" < trust threshold {b['trust_threshold']:g})."
            )
        else:
            ratio_r = "–" if b["ratio_eps_R"] is None else f"{b['ratio_eps_R']:.1f}x"
            cells = [_range(b, "eps_I"), f"{b['ratio_eps_I']:.1f}x", _range(plain, "eps_R")]
            cells += [_range(b, "eps_R"), ratio_r]
        rows.append([name, _range(plain, "eps_I"), *cells, seeds])
    return "\n".join([_grid(rows, header_rows=2), *notes])


def _information_table(results: dict) -> str:
    rows = [
        ["case", "group", "crlb %", "eps %, median / RMS", "", "", "ML", "crlb / RMS"],
        ["", "", "", "LSE", "bias-compensated", "ML", "converged", "(ML efficiency)"],
    ]
    for name in INFORMATION_CASES:
        info = results["information"][name]
        groups = [("I", "I")] + ([("R", "R")] if info["crlb_R"] is not None else [])
        for label, key in groups:
            cells = [
                f"{_num(info[f'eps_{key}_{est}_median'])} / {_num(info[f'eps_{key}_{est}_rms'])}"
                for est in ("lse", "bc", "ml")
            ]
            if not info["bias_compensated_trusted"]:
                cells[1] = "untrusted (= LSE)"
            rows.append(
                [
                    name if label == "I" else "",
                    f"eps({label})",
                    _num(info[f"crlb_{key}"]),
                    *cells,
                    f"{info['ml_converged_fraction']:.1%}" if label == "I" else "",
                    f"{info[f'efficiency_{key}']:.2f}",
                ]
            )
    return _grid(rows, header_rows=2)


def _flight_table(results: dict) -> str:
    rows = [
        ["maneuver", "clean", *[f"{label}" for label in FLIGHT_PRIORS], "", ""],
        ["", "crlb_I %", *["bound_I / bound_shape %" for _ in FLIGHT_PRIORS], "", ""],
    ]
    for name, row in results["flight"].items():
        cells = [
            f"{_num(row[label]['posterior_I'])} / {_num(row[label]['posterior_shape'])}"
            for label in FLIGHT_PRIORS
        ]
        rows.append([name, _num(row["crlb_I"]), *cells, "", ""])
    rows = [r[:-2] for r in rows]
    return _grid(rows, header_rows=2)


def _table1(results: dict) -> str:
    rows = [["command", "about c.m.: model", "paper", "about origin: model", "paper"]]
    cm_diff, origin_diff = 0.0, 0.0
    for row in results["table1"]:
        cm_diff = max(cm_diff, *np.abs(np.subtract(row["cm_model"], row["cm_paper"])))
        if row["origin_paper"] is not None:
            diff = np.abs(np.subtract(row["origin_model"], row["origin_paper"]))
            origin_diff = max(origin_diff, *diff)
        rows.append(
            [
                row["command"],
                _vector(row["cm_model"]),
                _vector(row["cm_paper"]),
                _vector(row["origin_model"]),
                _vector(row["origin_paper"]) if row["origin_paper"] else "– (none or garbled)",
            ]
        )
    match = "exactly" if cm_diff < 1e-12 else "only to within"
    note = (
        f"About the c.m. the model matches Table 1 {match} (max |model - paper| "
        f"{_num(float(cm_diff))} N m); about the origin it\ndiffers (by up to "
        f"{float(origin_diff):.4f} N m): Table 1's origin moments do not fit its c.m. moments "
        "with Table 2's c.m.,\nand the model keeps the c.m. moments, which drive the dynamics."
    )
    return "\n".join([_grid(rows), note])


def format_table(results: dict) -> str:
    """The reproduction as plain monospace text (also fit for a Markdown code block)."""
    n_seeds = results["cases"]["1n"]["n_seeds"]
    return "\n\n".join(
        [
            "Tanygin & Williams (1997), cases 1-4 and 7: this reproduction beside the paper.\n"
            "Nominal plant (Table 2) from rest, gyro 50 Hz. d = noise-free; n = 0.1 deg/s noise, "
            f"median [p10–p90] over {n_seeds} seeds\n(the paper shows one realisation). "
            "eps = |theta - theta_hat| / |theta| x 100 %.",
            _main_table(results),
            _rank_note(results),
            "Parameter SDs (ours from the residuals: noise-free, they measure integration and "
            "round-off alone;\nthe paper's from Tables 3-5, where 4d's I11 cell is lost)",
            _sd_table(results),
            "Bias-compensated LSE (beyond the paper: errors-in-variables correction for the known "
            f"0.1 deg/s noise), {n_seeds} seeds",
            _bias_table(results),
            "The information limit (beyond the paper): the Cramér–Rao bound of the same data "
            "(RMS relative error of an efficient\nestimator) beside the LSE, the bias-compensated "
            f"LSE and the output-error maximum-likelihood estimate, {n_seeds} seeds\n"
            "(3n: coast only, I23 known, the coast's initial rates estimated by ML)",
            _information_table(results),
            "The flight world (beyond the paper): the posterior (Van Trees) bound with the "
            "flight preset's jet and gyro errors\nas Gaussian priors, on the nominal plant, "
            "and with the gyro's scale and alignment (gyro perfect) or the jets'\nthrust and "
            "alignment (jets perfect) known exactly: what a ground calibration would buy",
            _flight_table(results),
            "SAFER model vs Table 1 (moments, N m)",
            _table1(results),
        ]
    )


# ----------------------------------------------------------------------------------------------
# Figures
# ----------------------------------------------------------------------------------------------


def cond_history(case: Case, record: Record) -> tuple[np.ndarray, np.ndarray]:
    """cond(Phi) after every sample (B, K) and whether Phi was full rank then (B, K).

    The incremental estimator records R_aug after each sample; solving that history as one
    batch gives cond at every prefix (`COND_CAP` while Phi is rank-deficient).
    """
    spec = case.spec
    moment, force, window, known = _inputs(case, spec, record)
    batch, k = window.shape
    estimator = EstimatorBatch(spec, batch, record.dt, record.measured[:, 0], known)
    history = estimator.update(record.measured[:, 1:], moment, force, window, record=True)
    n_red = history.shape[-1]
    prefix = solve_sqrt_information(
        spec,
        history.reshape(batch * k, n_red, n_red),
        np.cumsum(window, axis=1).reshape(-1),
        known_values=np.repeat(known, k, axis=0),
    )
    full_rank = ~prefix.rank_deficient & (prefix.cond < COND_CAP)
    return prefix.cond.reshape(batch, k), full_rank.reshape(batch, k)


def _figure(figsize: tuple[float, float]):
    """A matplotlib Figure drawn by the Agg backend (imported here: only the figures need it)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def write_figures(directory: str | Path, seed: int = 0) -> list[Path]:
    """Write the paper's Figs. 3-5 (rates and cond(Phi)) and Fig. 1 (polhodes) as PNGs.

    Each maneuver is flown noise-free and with one noise realisation (noise seed ``seed``);
    cond(Phi) is that of the maneuver's case in `FIGURE_CASES`, drawn from the sample on which
    Phi first has full rank.

    Returns:
        the files written: rates_cond_{single,triple,thrusting}.png and polhode.png in
        ``directory`` (created if needed).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    nominal = MODEL.nominal
    written: list[Path] = []
    records: dict[str, dict[str, Record]] = {}
    for name, number in FIGURE_CASES.items():
        maneuver = MANEUVERS[name]
        records[name] = {
            "noise-free": simulate_maneuver(maneuver, nominal, model=MODEL),
            "noisy": simulate_maneuver(
                maneuver, nominal, [np.random.default_rng(seed)], model=MODEL
            ),
        }
        clean, noisy = records[name]["noise-free"], records[name]["noisy"]
        fig = _figure((9, 7))
        rates_ax, cond_ax = fig.subplots(2, 1, sharex=True)
        for i, axis in enumerate("xyz"):
            color = f"C{i}"
            rates_ax.plot(noisy.t, np.rad2deg(noisy.measured[0, :, i]), ",", color=color)
            rates_ax.plot(clean.t, np.rad2deg(clean.true_rates[0, :, i]), color=color, label=axis)
        for j, segment in enumerate(maneuver.segments):
            for ax in (rates_ax, cond_ax):
                ax.axvspan(segment.start, segment.stop, color=("0.88", "0.94")[j % 2], zorder=0)
            rates_ax.text(
                (segment.start + segment.stop) / 2,
                1.0,
                segment.command,
                transform=rates_ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=7,
            )
        rates_ax.set_ylabel("body rate, deg/s")
        rates_ax.legend(fontsize=8, title="lines: true, dots: measured", title_fontsize=8)
        for label, record in records[name].items():
            cond, full_rank = cond_history(case_of(number), record)
            cond_ax.plot(record.t[1:], np.where(full_rank[0], cond[0], np.nan), label=label)
        cond_ax.set_yscale("log")
        cond_ax.set_xlabel("time, s")
        cond_ax.set_ylabel("cond(Phi)")
        cond_ax.legend(fontsize=8)
        fig.suptitle(f"{maneuver.name}: rates and cond(Phi) of case {number} (noise seed {seed})")
        path = directory / f"rates_cond_{name}.png"
        fig.savefig(path, dpi=110)
        written.append(path)
    path = directory / "polhode.png"
    _polhode_figure({name: records[name] for name in ("single", "triple")}).savefig(path, dpi=110)
    written.append(path)
    return written


def _polhode_figure(records: dict[str, dict[str, Record]]):
    """Fig. 1: coast polhodes v = w / sqrt(2 T_r) on the normalized energy ellipsoid v^T I v = 1.

    T_r = 1/2 w^T I w (J) with the true I (kg m^2) and the measured w (rad/s), so v is in
    kg^-1/2 m^-1 and every measured sample lies on the ellipsoid (noise scatters it along it).
    """
    inertia = MODEL.nominal.inertia
    fig = _figure((8, 7))
    ax = fig.add_subplot(projection="3d")
    # The ellipsoid's points: v = Q diag(lambda)^-1/2 u for unit u, with I = Q diag(lambda) Q^T.
    moments, axes = np.linalg.eigh(inertia)
    lon, colat = np.meshgrid(np.linspace(0, 2 * np.pi, 37), np.linspace(0, np.pi, 19))
    sphere = np.stack([np.cos(lon) * np.sin(colat), np.sin(lon) * np.sin(colat), np.cos(colat)])
    ellipsoid = np.einsum("ij,j...->i...", axes / np.sqrt(moments), sphere)
    ax.plot_wireframe(*ellipsoid, color="0.75", linewidth=0.4)
    coast = COMMAND_NAMES.index("coast")
    for color, (name, pair) in zip(("C0", "C3"), records.items(), strict=True):
        for label, record in pair.items():
            rates = record.measured[0, 1:]
            energy = kinetic_energy(rates, inertia)
            on_coast = (record.command == coast) & (energy > 0)
            v = rates / np.sqrt(2.0 * np.where(on_coast, energy, 1.0))[:, None]
            # One curve per coast (the triple spin-up has three).
            runs = np.split(np.arange(on_coast.size), np.flatnonzero(np.diff(on_coast)) + 1)
            for j, run in enumerate(run for run in runs if on_coast[run[0]]):
                style = (
                    {"linewidth": 1.5}
                    if label == "noise-free"
                    else {"linestyle": "none", "marker": ".", "markersize": 1, "alpha": 0.4}
                )
                if j == 0:
                    style["label"] = f"{MANEUVERS[name].name}, {label}"
                ax.plot(*v[run].T, color=color, **style)
    reach = 1.05 / np.sqrt(moments[0])
    ax.set(xlim=(-reach, reach), ylim=(-reach, reach), zlim=(-reach, reach))
    ax.set_box_aspect((1, 1, 1))
    ax.set(xlabel="vx", ylabel="vy", zlabel="vz")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Coast polhodes on the normalized energy ellipsoid v^T I v = 1")
    return fig
