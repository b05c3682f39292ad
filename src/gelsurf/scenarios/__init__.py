"""Registered scenarios of ``gelsurf run SCENARIO``: each is a :class:`~.base.Scenario`, with
``name``, ``schema`` and ``run(config, out, options) -> summary`` (``options``: the
:class:`gelsurf.runner.RunOptions` of the run)."""

from . import bilayer_comparison, crawler, drug_release, free_swelling, model, spreading

SCENARIOS = {s.name: s for s in (free_swelling.SCENARIO, drug_release.SCENARIO, bilayer_comparison.SCENARIO,
                                 crawler.SCENARIO, spreading.SCENARIO, model.SCENARIO)}
