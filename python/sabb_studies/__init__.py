"""The paper's parametric studies (Zhuo, Zhou & Yang 2014, section 4) run through the SABB FMU.

- :mod:`sabb_studies.simulate`: one run of the FMU (fmpy's FMU2Slave), constant or ramped speed;
- :mod:`sabb_studies.analysis`: spectra and the metrics of a run;
- :mod:`sabb_studies.sweep`: a study is data (TOML); its cases run in parallel on Dask;
- :mod:`sabb_studies.defects`: spalls: fault frequencies, envelope spectra, the defect study;
- :mod:`sabb_studies.report`: figures, CSV and the HTML index.
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_FMU = ROOT / "target" / "fmu" / "sabb.fmu"
STUDIES = Path(__file__).resolve().parent / "studies"
