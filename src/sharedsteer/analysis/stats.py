"""Statistics reported the way the dissertation reports them (spec 2.2.6, 3.2.8): one import for
the models, their follow-up tests and the corrections.

The statistics live in four modules, one idea each; this module gathers their public names (and
keeps ``from sharedsteer.analysis.stats import ...`` working as before the split):

* :mod:`sharedsteer.analysis.corrections` - :func:`holm` (sequential Bonferroni) and
  :func:`bonferroni` adjusted p values.
* :mod:`sharedsteer.analysis.modelfit` - :class:`ModelFit`, the fitted model every fit returns:
  Wald and likelihood-ratio tests of main effects and interactions, simple main effects,
  estimated marginal means, pairwise comparisons with their corrections, Satterthwaite
  degrees of freedom; the design matrices (treatment coding, Type III contrasts); the scoped
  settings :func:`likelihood_ratio_when_separated` and :func:`run_random_effect`.
* :mod:`sharedsteer.analysis.glmm` - :func:`fit_glmm_binomial`, the random-intercept logistic
  GLMM of the hits (Laplace or adaptive Gauss-Hermite, the estimator of ``lme4::glmer``;
  optionally with a random intercept per run within the participant, Laplace), and
  :func:`glmm_loglik`.
* :mod:`sharedsteer.analysis.lmm` - :func:`fit_lmm`, the linear mixed model of the continuous
  metrics (random intercept per participant, optionally one per run within it), and
  ``lmm_run_effect``, the former name of :func:`run_random_effect`.
* :mod:`sharedsteer.analysis.regression` - :func:`fit_poisson` (hit counts) and
  :func:`anova_type3` (survey ratings).

``docs/statistics.md`` describes the methods and what they are checked against.
"""

from __future__ import annotations

# besides the public names, the private ones that code and tests written before the split reach
# through this module (design matrices, the GLMM objective, the LMM profile, the BLAS guard)
from sharedsteer.analysis.corrections import bonferroni, holm
from sharedsteer.analysis.glmm import (FLAT_CURVATURE, MAX_QUADRATURE, SIGMA_BOUNDARY, _covariance,
                                       _GlmmObjective, _NestedGlmmObjective, _scipy_blas_threads, fit_glmm_binomial,
                                       glmm_loglik)
from sharedsteer.analysis.lmm import (_fit_random_intercept, _NestedInterceptProfile, _RandomInterceptProfile,
                                      fit_lmm, lmm_run_effect)
from sharedsteer.analysis.modelfit import (ModelFit, _build_design, _Design, _group_index, _hessian, _run_index,
                                           _separation_warnings, likelihood_ratio_when_separated, run_random_effect)
from sharedsteer.analysis.regression import anova_type3, fit_poisson

__all__ = [
    "ModelFit",
    "fit_glmm_binomial",
    "fit_lmm",
    "fit_poisson",
    "anova_type3",
    "holm",
    "bonferroni",
    "glmm_loglik",
    "likelihood_ratio_when_separated",
    "lmm_run_effect",
    "run_random_effect",
]
