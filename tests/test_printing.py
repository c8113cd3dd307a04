"""Values print to their precision: no float noise from unit conversions, a value ± error rounded to the
error's digits, a value within its error of zero as 0 ± e."""

from __future__ import annotations

import re

import numpy as np
import pytest

from hiscli.output.tables import clean_float, fmt_pm


@pytest.mark.parametrize("value,err,text", [
    (2.676e9, 4.8e6, "2.676e+09 ± 4.8e+06"),
    (2.66823e9, 1.1e6, "2.6682e+09 ± 1.1e+06"),
    (4.701e-11, 0.00023, "0 ± 0.00023"),
    (2.041e-05, 59.0, "0 ± 59"),
    (7.616e5, 8e5, "7.6e+05 ± 8e+05"),
    (0.0301246, 1.7e-5, "0.030125 ± 1.7e-05"),
    (-12.3456, 0.21, "-12.35 ± 0.21"),
])
def test_value_to_the_precision_of_its_error(value, err, text):
    assert fmt_pm(value, err) == text


def test_no_error_prints_the_value_alone():
    assert fmt_pm(1.5, float("nan")) == "1.5"
    assert fmt_pm(1.5, 0.0) == "1.5 ± 0"


def test_unit_conversion_noise_is_cleaned():
    assert 30.1 * 1e-3 != 0.0301  # the noise this removes
    assert clean_float(30.1 * 1e-3) == 0.0301 and clean_float(1 / 3) == pytest.approx(1 / 3, rel=1e-12)


def test_check_config_prints_no_float_noise(run_his, config_path):
    code, out, _ = run_his("check-config", config_path)
    assert code == 0 and "bore: 0.0301\n" in out
    for number in re.findall(r"\d+\.\d+(?:e[-+]?\d+)?", out):
        digits = number.split("e")[0].replace(".", "").strip("0")
        assert len(digits) <= 12, number  # e.g. 0.030100000000000002 has 17


def test_fit_report_prints_values_to_their_errors_precision():
    from hiscli.fitting.params import Param, least_squares_fit

    x = np.linspace(0, 1, 20)
    y = 2.0 + 3.0 * x + np.random.default_rng(1).normal(0, 0.01, x.size)

    def residual(p):
        return (p["a"] + p["b"] * x - y) / 0.01

    rep = least_squares_fit(residual, [Param("a", 1.0, -10, 10), Param("b", 1.0, -10, 10)])
    text = str(rep)
    for line in (ln for ln in text.splitlines() if " = " in ln):
        value, err = line.split("=", 1)[1].split("(")[0].split("±")
        e = float(err)
        last = np.floor(np.log10(e)) - 1  # the error's second digit
        v = value.strip()
        decimals = len(v.split(".")[1]) if "." in v and "e" not in v else 0
        assert decimals <= max(0, -last), line
