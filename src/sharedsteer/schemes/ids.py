"""The identifiers and printed names of the schemes, without the code that builds them.

Kept apart from :mod:`sharedsteer.schemes.registry`, which needs the torque laws (and through
them the compiled backend, numba): the command line offers these identifiers as ``--scheme``
choices, and ``sharedsteer --help`` must not pay for a compiler it does not use
(docs/architecture.md). The registry builds its schemes from these names; they are defined here
only.
"""

from __future__ import annotations

__all__ = ["CHAPTER2", "CHAPTER3", "SCHEME_IDS", "LABELS"]

CHAPTER2 = ("manual", "automatic", "active_safety", "autopilot", "hsc", "adaptive_hsc")
"""The schemes of Chapter 2 (2.2.4) and the adaptive scheme of 6.3.1 (``adaptive_hsc``)."""

CHAPTER3 = ("coupled_low", "coupled_high", "decoupled")
"""The schemes of Chapter 3 (3.2.4, Table 3.1)."""

SCHEME_IDS = CHAPTER2 + CHAPTER3
"""Identifiers: ``manual`` serves as Manual Control (Ch. 2) and Manual Driving (Ch. 3)."""

LABELS = {"manual": "Manual Control", "automatic": "Automatic Control", "active_safety": "Active Safety",
          "autopilot": "Autopilot", "hsc": "Haptic Shared Control",
          "adaptive_hsc": "Adaptive Haptic Shared Control", "coupled_low": "Coupled Low",
          "coupled_high": "Coupled High", "decoupled": "Decoupled with Feedback"}
"""The names the spec prints for each scheme (figures, tables, the browser UI)."""
