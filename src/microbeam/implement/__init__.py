"""From the continuous law to a controller one could build: sampling, delay, saturation, noise, observer.

* :mod:`~microbeam.implement.implementation` - :class:`Implementation`: rate, delay, sensors, observer, noise,
  saturation, seed (carried by every result);
* :mod:`~microbeam.implement.sensors` - the outputs (hub angle, tip deflection, root strain);
* :mod:`~microbeam.implement.noisespec` - :class:`NoiseSpec`: densities in physical units, converter bits;
* :mod:`~microbeam.implement.continuous` - the continuous loop split into plant and law, its delay margin;
* :mod:`~microbeam.implement.sampling` - exact ZOH with a fractional delay (Van Loan), spectral radius;
* :mod:`~microbeam.implement.observer` - Luenberger (pole placement) and Kalman (``dlqe``) gains;
* :mod:`~microbeam.implement.loop` - the linearised sampled loop ``z[k+1] = F z + G nu``;
* :mod:`~microbeam.implement.rates` - spectral radius against rate, minimum stable rate;
* :mod:`~microbeam.implement.ratemap` - stability map over rate and delay (dataset);
* :mod:`~microbeam.implement.noise` - stationary RMS (discrete Lyapunov) and its Monte Carlo check;
* :mod:`~microbeam.implement.hybrid` / :mod:`~microbeam.implement.kernel` - the hybrid nonlinear simulation,
  :mod:`~microbeam.implement.trajectory` its dataset;
* :mod:`~microbeam.implement.saturation` - the region that converges under torque saturation;
* :mod:`~microbeam.implement.separation` - critical plant errors of the sampled loops;
* :mod:`~microbeam.implement.analysis` - :func:`analyse`, what ``microbeam implement`` prints.
"""

from microbeam.implement.analysis import ImplementationReport, analyse
from microbeam.implement.continuous import DelayMargin, LinearLoop, delay_margin, design_loop, linear_loop
from microbeam.implement.hybrid import HybridSetup, hybrid_setup, simulate_hybrid
from microbeam.implement.implementation import OBSERVERS, Implementation
from microbeam.implement.loop import DigitalLoop, digital_loop
from microbeam.implement.noise import MonteCarloRMS, NoiseRMS, monte_carlo_rms, stationary_rms
from microbeam.implement.noisespec import DEFAULT_NOISE, NoiseSpec
from microbeam.implement.observer import Observer, continuous_kalman_gain, kalman_gain, luenberger_gain
from microbeam.implement.ratemap import rate_map
from microbeam.implement.rates import MinRateResult, min_sample_rate
from microbeam.implement.sampling import SampledPlant, sample, spectral_radius, state_feedback, zoh
from microbeam.implement.saturation import LevelSet, SaturationRegion, lyapunov_level, saturation_region
from microbeam.implement.sensors import SENSORS
from microbeam.implement.separation import SampledRobustness, critical_errors
from microbeam.implement.trajectory import HybridResult

__all__ = [
    "DEFAULT_NOISE",
    "OBSERVERS",
    "SENSORS",
    "DelayMargin",
    "DigitalLoop",
    "HybridResult",
    "HybridSetup",
    "Implementation",
    "ImplementationReport",
    "LevelSet",
    "LinearLoop",
    "MinRateResult",
    "MonteCarloRMS",
    "NoiseRMS",
    "NoiseSpec",
    "Observer",
    "SampledPlant",
    "SampledRobustness",
    "SaturationRegion",
    "analyse",
    "continuous_kalman_gain",
    "critical_errors",
    "delay_margin",
    "design_loop",
    "digital_loop",
    "hybrid_setup",
    "kalman_gain",
    "linear_loop",
    "luenberger_gain",
    "lyapunov_level",
    "min_sample_rate",
    "monte_carlo_rms",
    "rate_map",
    "sample",
    "saturation_region",
    "simulate_hybrid",
    "spectral_radius",
    "state_feedback",
    "stationary_rms",
    "zoh",
]
