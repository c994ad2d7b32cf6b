"""Condition-monitoring signal core (no ROS import).

Pipeline (Randall & Antoni 2011, with calibrated decisions) — see ``pipeline`` for the steps:
order tracking by angular resampling (``order_tracking``), removal of the shaft-synchronous
content, spectral kurtosis band selection (``kurtogram``), squared-envelope spectrum with a
random-phase noise floor (``envelope``), per-band detection at a set false-alarm probability
(``detection``), persistence and ok|warn|alarm states (``streaming.PointMonitor``), after the
sensor check of each window (``sensor_check``).

Public API:
    BearingGeometry, GearGeometry, CatalogueInputs, BAND_NAMES, band_frequencies,
    catalogue_inputs_from_config                                   (bands)
    WindowAnalyzer (pipeline); MonitorSettings, PointReport, BandResult, parse_demod_band, DemodBandError (report)
    PointMonitor, Baseline (streaming); SensorCheckSettings, SensorStatus (sensor_check)
    synthesize, Fault                                              (synthetic, test signals)
    analyze_bag, ConfigCatalogueError                              (bag_analysis, the monitor over a bag)
    read_baselines, write_baselines, frozen_baselines, BaselineFileError, json_safe   (baseline_file)
"""
from loco_vib.monitor.bag_analysis import ConfigCatalogueError, analyze_bag  # noqa: F401
from loco_vib.monitor.bands import (BAND_NAMES, BearingGeometry, CatalogueInputs, GearGeometry,  # noqa: F401
                                    band_frequencies, catalogue_inputs_from_config)
from loco_vib.monitor.baseline_file import (BaselineFileError, frozen_baselines, json_safe,  # noqa: F401
                                            read_baselines, write_baselines)
from loco_vib.monitor.pipeline import WindowAnalyzer  # noqa: F401
from loco_vib.monitor.report import BandResult, DemodBandError, MonitorSettings, PointReport, parse_demod_band  # noqa: F401
from loco_vib.monitor.sensor_check import SensorCheckSettings, SensorStatus  # noqa: F401
from loco_vib.monitor.streaming import Baseline, PointMonitor  # noqa: F401

__all__ = ['BAND_NAMES', 'BearingGeometry', 'CatalogueInputs', 'GearGeometry', 'band_frequencies',
           'catalogue_inputs_from_config', 'BandResult', 'MonitorSettings', 'PointMonitor', 'PointReport',
           'WindowAnalyzer', 'parse_demod_band', 'DemodBandError', 'Baseline', 'SensorCheckSettings', 'SensorStatus',
           'analyze_bag', 'ConfigCatalogueError', 'BaselineFileError', 'frozen_baselines', 'json_safe',
           'read_baselines', 'write_baselines']
