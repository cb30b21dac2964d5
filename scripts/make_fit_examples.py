"""Write the example measured curves of examples/ (docs/guides/fitting.md).

* ``pet-tensile.csv``: the warp and weft elongation of the PET preset under
  uniaxial warp tension (punctual contact, 24 segments per half-wave, 12
  loads to 5 N), with Gaussian noise of 1 % of each column's largest value
  (seed 2014); the noise levels are stated in the header.
* ``pet-warp-compression.csv``: the PET warp's Kawabata compression, Eq. 19
  d = C(1 − exp(−K·N/L_c)) with C = 0.56e-4 m, K = 0.44e-4 m/N and L_c the
  weft diameter 0.45 mm, 16 forces to 20 N, noise 1 % of C (seed 2014).

    python scripts/make_fit_examples.py [--out examples]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from woven_nlp.physics import kawabata
from woven_nlp.scene import presets
from woven_nlp import sweep

SEED = 2014
NOISE_FRACTION = 0.01


def tensile_scene():
    return presets.get("pet").with_values({"contact.points": 1,
                                           "discretization.segments_per_half_wave": 24})


def _write(path: Path, header: list[str], columns: dict[str, np.ndarray]) -> None:
    lines = [f"# {h}" for h in header] + [",".join(columns)]
    for row in zip(*columns.values()):
        lines.append(",".join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n")


def make(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    loads = [0.0, *np.linspace(5.0 / 12, 5.0, 12)]
    result = sweep(tensile_scene(), loads=loads, progress=False)
    cols = {"load_warp_N": result["load_warp_N"]}
    header = ["PET preset, punctual contact, 24 segments per half-wave, uniaxial warp tension",
              f"Gaussian noise 1 % of each column's largest value, seed {SEED}"]
    for name in ("du_warp_m", "du_weft_m"):
        sigma = NOISE_FRACTION * float(np.max(np.abs(result[name])))
        cols[name] = result[name] + rng.normal(0.0, sigma, len(loads))
        header.append(f"noise_{name} = {sigma!r}")
    tensile = out / "pet-tensile.csv"
    _write(tensile, header, cols)

    warp, weft = presets.get("pet").warp, presets.get("pet").weft
    force = np.linspace(20.0 / 16, 20.0, 16)
    d = kawabata.compression_from_force(force, warp.kawabata_C_m, warp.kawabata_K_m_per_N,
                                        weft.diameter_m)
    sigma = NOISE_FRACTION * warp.kawabata_C_m
    compression = out / "pet-warp-compression.csv"
    _write(compression, ["PET warp, Eq. 19 with the preset's C and K, L_c = weft diameter",
                         f"Gaussian noise 1 % of C, seed {SEED}", "yarn = warp",
                         f"noise_compression_m = {sigma!r}"],
           {"force_N": force, "compression_m": d + rng.normal(0.0, sigma, force.size)})
    return [tensile, compression]


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "examples"))
    for path in make(Path(ap.parse_args().out)):
        print(f"wrote {path}")
