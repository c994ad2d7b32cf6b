"""Condition-monitoring signal core (no ROS import).

Pipeline (Randall & Antoni 2011, with calibrated decisions) — see ``pipeline`` for the steps:
order tracking by angular resampling (``order_tracking``), removal of the shaft-synchronous
content, spectral kurtosis band selection (``kurtogram``), squared-envelope spectrum with a
random-phase noise floor (``envelope``), per-band detection at a set false-alarm probability
(``detection``), persistence and ok|warn|alarm states (``pipeline.PointMonitor``).

Public API:
    BearingGeometry, GearGeometry, CatalogueInputs, BAND_NAMES, band_frequencies,
    catalogue_inputs_from_config                                   (bands)
    MonitorSettings, WindowAnalyzer, PointMonitor, PointReport, BandResult, parse_demod_band   (pipeline)
    synthesize, Fault                                              (synthetic, test signals)
"""
from loco_vib.monitor.bands import (BAND_NAMES, BearingGeometry, CatalogueInputs, GearGeometry,  # noqa: F401
                                    band_frequencies, catalogue_inputs_from_config)
from loco_vib.monitor.pipeline import (BandResult, MonitorSettings, PointMonitor, PointReport,  # noqa: F401
                                       WindowAnalyzer, parse_demod_band)

__all__ = ['BAND_NAMES', 'BearingGeometry', 'CatalogueInputs', 'GearGeometry', 'band_frequencies',
           'catalogue_inputs_from_config', 'BandResult', 'MonitorSettings', 'PointMonitor', 'PointReport',
           'WindowAnalyzer', 'parse_demod_band']
