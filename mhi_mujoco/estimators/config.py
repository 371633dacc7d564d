"""The ``[estimator]`` section of a scenario: which estimator, and each one's parameters.

```toml
[estimator]
name = "kalman"            # any registered estimator (built-in or plug-in)

[estimator.kalman]         # the parameters of one estimator, in a table named after it
velocity = "wheel"

[estimator.smoother]       # tables for other estimators may stay: `--estimator all`
gain = 0.3                 # runs each with its own
```

``gain`` directly under ``[estimator]`` is the older spelling of the smoother gain K: it
applies to every estimator whose parameters mark a field as equation 3's K
(:class:`~mhi_mujoco.estimators.gain.SmootherGain`: ``smoother``, ``smoother_predict``,
``fusion``) unless its own table sets one.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from typing import Any

from mhi_mujoco.core.components import ComponentTable
from mhi_mujoco.estimators.gain import smoother_gain_field, validate_gain
from mhi_mujoco.estimators.registry import ESTIMATOR, get_estimator


@dataclasses.dataclass(frozen=True, kw_only=True)
class EstimatorCfg(ComponentTable, kind=ESTIMATOR):
    """Which estimator feeds the impedance controller, and the estimators' parameters.

    Attributes:
      name: a registered estimator (``mhi-mujoco list`` shows them).
      gain: the smoother gain K in (0, 1] of the estimators that take one; 0 (the
        default) means "from equation 3" (or the estimator's own table).
      params: each estimator's own table, by estimator name.
    """

    name: str = "smoother"
    gain: float = 0.0
    # Compared, but not hashed (a dict is not hashable): equal configurations still hash
    # equal, since they share name and gain.
    params: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        self._check_selected()
        if self.gain != 0.0:
            validate_gain(self.gain, "estimator.gain")
        self._check_params()

    def params_for(self, name: str | None = None) -> dict[str, Any]:
        """The parameters estimator ``name`` (default: the selected one) runs with."""
        name = self.name if name is None else name
        table = dict(self.params.get(name, {}))
        field = smoother_gain_field(getattr(get_estimator(name), "Params", None))
        if self.gain and field is not None and not table.get(field):
            table[field] = self.gain
        return table

    def group_key(self) -> tuple[str, str]:
        """Trials with equal keys share one estimator object."""
        return self.name, json.dumps(self.params_for(), sort_keys=True, default=str)
