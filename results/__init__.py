"""The results format, below both the runner (``bench``) and the report
(``reports``): the versioned result store (``results.store``), the metric
registry and its code hash (``results.metrics``), the whole-image metrics
(``results.image_metrics``), the one tone map (``results.tonemap``) and the
one re-score loop (``results.rescore``). Nothing here runs a method."""
