"""``egocp reproduce``'s options, every one checked before any work (nothing is generated,
computed or written for a run that would be refused later).

==============  ================================================================================
option          accepted
==============  ================================================================================
``--data``      ``synthetic`` or an existing folder (an EPIC-Fields root)
``--profile``   ``quick``, ``default`` or ``full``
``--scheduler`` a Dask address (``tcp://HOST:PORT`` or ``HOST:PORT``) where a scheduler answers
``--workers``   an integer >= 1 (left out: one per CPU core)
``--alpha``     a number in the open interval (0, 1)
``--resplits``  an integer >= 1
``--seed``      an integer >= 0
``--backbone``  ``auto``, ``disk``, ``image-stats`` or a DINOv2 name (``dinov2-vits14``, ...)
``--dinov2``    an existing folder holding ``config.json`` (``save_pretrained`` layout), used by
                ``auto`` or a DINOv2 ``--backbone`` only; with it, weights that do not load are an
                error, never a silent fall back to DISK
``--real-data`` where given, an existing folder whose ``<name>_groundtruth.<ext>`` files and
                optional manifest (``manifest.json`` / ``manifest.csv``) the real-motion arm accepts
                (:func:`egocp.study.real_motion_inputs.find_sequences`)
``--output``    a folder (created) or absent, not a file
``--project``   a checkout of the repository (its ``notebooks/``; checked where notebooks run)
==============  ================================================================================

The switches ``--no-weights-install``, ``--skip-notebooks``, ``--no-site`` and ``--no-paper``
are the booleans ``install_weights``, ``notebooks``, ``site`` and ``paper``.

Each refusal is one ``ValueError`` line that names the option and the value, which the
command line prints with exit status 2.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from pathlib import Path

from egocp.geometry.validation import check_int
from egocp.predictors.scheduler import check_scheduler, check_workers

__all__ = ["ReproduceOptions", "check_options", "BACKBONE_CHOICES"]

#: ``--backbone`` values other than the DINOv2 names of :data:`egocp.difficulty.backbones.DINOV2_MODELS`.
BACKBONE_CHOICES = ("auto", "disk", "image-stats")


@dataclass(frozen=True)
class ReproduceOptions:
    """Every option of a study run (the table of the module docstring).

    Built directly (``ReproduceOptions(profile="quick")``) the values are as given;
    :meth:`checked` (or :func:`check_options`) returns them checked and normalised
    (``workers`` an int or None, ``alpha`` a float, ``dinov2`` and ``real_data`` absolute path
    strings or None).
    """

    data: str = "synthetic"
    profile: str = "default"
    scheduler: str | None = None
    workers: int | None = None
    alpha: float = 0.1
    resplits: int = 1000
    seed: int = 0
    backbone: str = "auto"
    dinov2: str | None = None
    real_data: str | None = None
    output: str | None = None
    project: str = "."
    install_weights: bool = True
    notebooks: bool = True
    site: bool = True
    paper: bool = True

    def checked(self, connect: bool = True) -> "ReproduceOptions":
        """These options checked (:func:`check_options`); ``ValueError`` names the first bad one."""
        return check_options(**{f.name: getattr(self, f.name) for f in fields(self)}, connect=connect)


def _alpha(alpha) -> float:
    ok = isinstance(alpha, numbers.Real) and not isinstance(alpha, bool) and math.isfinite(float(alpha))
    if not ok or not 0 < float(alpha) < 1:
        raise ValueError(f"--alpha {alpha!r}: must be a number in (0, 1), e.g. 0.1 for 90 % coverage")
    return float(alpha)


def _count(value, option: str, minimum: int) -> int:
    try:
        n = check_int(value, option)
    except ValueError:
        raise ValueError(f"{option} {value!r}: must be an integer >= {minimum}") from None
    if n < minimum:
        raise ValueError(f"{option} {n}: must be an integer >= {minimum}")
    return n


def _folder(value, option: str, what: str) -> Path:
    p = Path(value).expanduser()
    if not p.exists():
        raise ValueError(f"{option} {value}: no such folder ({what})")
    if not p.is_dir():
        raise ValueError(f"{option} {value}: is a file, not a folder ({what})")
    return p.resolve()


def _backbone(backbone: str, dinov2) -> tuple[str, str | None]:
    from egocp.difficulty.backbones import DINOV2_MODELS

    if backbone not in BACKBONE_CHOICES and backbone not in DINOV2_MODELS:
        raise ValueError(f"--backbone {backbone!r}: expected one of {', '.join(BACKBONE_CHOICES)} or a DINOv2 name "
                         f"({', '.join(sorted(DINOV2_MODELS))})")
    if dinov2 is None:
        return backbone, None
    if backbone in ("disk", "image-stats"):
        raise ValueError(f"--dinov2 {dinov2}: only a DINOv2 backbone reads it, and --backbone {backbone} is not "
                         "one (leave out --dinov2, or use --backbone auto or dinov2-...)")
    folder = _folder(dinov2, "--dinov2", "a DINOv2 folder saved with save_pretrained")
    if not (folder / "config.json").is_file():
        raise ValueError(f"--dinov2 {dinov2}: not a DINOv2 folder (no config.json; save_pretrained writes "
                         "config.json and model.safetensors)")
    return backbone, str(folder)


def check_options(data: str = "synthetic", profile: str = "default", scheduler=None, workers=None, alpha=0.1,
                  resplits=1000, seed=0, backbone: str = "auto", dinov2=None, real_data=None,
                  output=None, project=".", install_weights: bool = True, notebooks: bool = True,
                  site: bool = True, paper: bool = True, connect: bool = True) -> ReproduceOptions:
    """Check every option of ``egocp reproduce`` (the table of the module docstring).

    Parameters
    ----------
    data, profile, scheduler, workers, alpha, resplits, seed, backbone, dinov2, real_data, output, project
        The options of the module docstring's table.
    install_weights, notebooks, site, paper : bool
        Install absent LightGlue weights; run the notebooks; build the site; build the paper.
    connect : bool
        Also check that a ``tcp`` scheduler accepts a connection (5 s at most).

    Returns
    -------
    ReproduceOptions

    Raises
    ------
    ValueError
        The first bad option, in one line naming it and its value.
    """
    from egocp.study.run.profiles import PROFILES

    if data != "synthetic":
        _folder(data, "--data", "give an EPIC-Fields root or 'synthetic'")
    if profile not in PROFILES:
        raise ValueError(f"--profile {profile!r}: expected one of {', '.join(PROFILES)}")
    scheduler = check_scheduler(scheduler, "--scheduler", connect=connect)
    workers = check_workers(workers, "--workers")
    alpha = _alpha(alpha)
    resplits = _count(resplits, "--resplits", 1)
    seed = _count(seed, "--seed", 0)
    backbone, dinov2 = _backbone(backbone, dinov2)
    if real_data is not None:
        real_data = str(_folder(real_data, "--real-data", "the TUM fr1/xyz trajectories"))
        from egocp.study.real_motion_inputs import find_sequences

        try:
            find_sequences(real_data)
        except ValueError as exc:
            raise ValueError(f"--real-data {real_data}: {exc}") from None
    if output is not None and Path(output).expanduser().exists() and not Path(output).expanduser().is_dir():
        raise ValueError(f"--output {output}: is a file, not a folder")
    for name, value in (("install_weights", install_weights), ("notebooks", notebooks), ("site", site),
                        ("paper", paper)):
        if not isinstance(value, bool):
            raise ValueError(f"{name} {value!r}: must be True or False")
    return ReproduceOptions(data, profile, scheduler, workers, alpha, resplits, seed, backbone, dinov2, real_data,
                            output, str(project), install_weights, notebooks, site, paper)
