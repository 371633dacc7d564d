import itertools
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from mhi_mujoco.estimators import builtin_estimators
from mhi_mujoco.outputs.recording.style import BOUND, ESTIMATOR_COLORS, TRUE, color

BUILT_INS = builtin_estimators()
LABELS = [*BUILT_INS, "smoother_2", "smoother_3", "alpha_beta_2", "my_ekf", "my_ekf_2", "ukf"]


def _distance(a, b) -> float:
    return float(np.linalg.norm(np.subtract(a, b, dtype=float)))


def test_raw_and_smoother_keep_their_colours():
    assert color("raw") == (230, 85, 50)
    assert color("smoother") == (40, 120, 220)


def test_built_ins_are_pairwise_distinct():
    colours = [color(name) for name in BUILT_INS]
    assert set(BUILT_INS) <= set(ESTIMATOR_COLORS)
    # 60 of 441 (the RGB cube's diagonal): far enough apart to tell lines apart.
    for a, b in itertools.combinations([*colours, TRUE, BOUND], 2):
        assert _distance(a, b) > 60.0, (a, b)


def test_other_names_get_palette_colours_apart_from_the_built_ins():
    names = [f"plugin{i}" for i in range(200)]
    colours = {color(name) for name in names}
    # 200 names over a palette of 10: a checksum spreads them over nearly all of it.
    assert len(colours) >= 8
    for rgb in colours:
        for fixed in [*ESTIMATOR_COLORS.values(), TRUE, BOUND]:
            assert _distance(rgb, fixed) > 60.0, (rgb, fixed)  # as for the built-ins


def test_a_repeat_gets_a_variant_of_its_base_colour():
    for name in ("smoother", "alpha_beta", "my_ekf"):
        variants = [color(name)] + [color(f"{name}_{i}") for i in range(2, 6)]
        assert len(set(variants)) == len(variants)
        # A mix toward white or black keeps the hue: every variant is the base moved
        # along one line through it, so its RGB steps all have the same sign.
        base = np.array(variants[0])
        for variant in variants[1:]:
            step = np.array(variant) - base
            assert (step >= 0).all() or (step <= 0).all(), (name, variant)


def test_every_label_gets_a_valid_rgb():
    for label in LABELS:
        rgb = color(label)
        assert len(rgb) == 3 and all(isinstance(c, int) and 0 <= c <= 255 for c in rgb)


@pytest.mark.slow
def test_colours_are_the_same_in_another_process():
    code = (
        "import json; from mhi_mujoco.outputs.recording.style import color; "
        f"print(json.dumps([color(n) for n in {LABELS!r}]))"
    )
    here = [list(color(label)) for label in LABELS]
    for seed in ("1", "12345"):  # string hashing differs with the seed
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        assert json.loads(out.stdout) == here
