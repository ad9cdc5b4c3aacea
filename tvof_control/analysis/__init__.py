"""Analysis on top of the certificates and the exact spectra: delay brackets and delay studies.

:mod:`~tvof_control.analysis.bracket` brackets the largest stable time-varying delay between
an LMI certificate and a destabilizing admissible delay signal (a Floquet witness);
:mod:`~tvof_control.analysis.delays` computes the certified and exact delay margins of an
observer gain over a grid of delay-rate bounds, as a result object (:class:`DelayStudy`)
that plotting draws; :mod:`~tvof_control.analysis.roots` computes the characteristic roots
the root figures draw (:class:`CharacteristicRoots`, :class:`TopologyRoots`);
:mod:`~tvof_control.analysis.figure_inputs` computes everything the paper's figure set
needs beyond the simulation (:class:`FigureResults`); :mod:`~tvof_control.analysis.sampling`
certifies the largest sampling period of sampled links (the input-delay approach) with an
exact upper bound."""

from .bracket import (
    DelayBracket,
    DelayWitness,
    bracket_study,
    delay_bracket,
    delay_bracket_system,
    floquet_multiplier,
)
from .delays import BRACKET_TOL, DelayStudy, delay_study, estimate_certification_cost
from .figure_inputs import FigureResults, figure_results
from .roots import CharacteristicRoots, TopologyRoots, network_roots, observer_roots
from .sampling import SampledMargin, max_sampling_period, sampled_spectral_radius

__all__ = [
    "DelayBracket",
    "DelayWitness",
    "bracket_study",
    "delay_bracket",
    "delay_bracket_system",
    "floquet_multiplier",
    "BRACKET_TOL",
    "DelayStudy",
    "delay_study",
    "estimate_certification_cost",
    "CharacteristicRoots",
    "TopologyRoots",
    "observer_roots",
    "network_roots",
    "FigureResults",
    "figure_results",
    "SampledMargin",
    "max_sampling_period",
    "sampled_spectral_radius",
]
