"""The command-line wing: ``train`` (``robust-ac-train``, ``python train.py``), ``perturb``,
``plot`` and ``diagnose`` (``robust-ac-perturb``, ``robust-ac-plot``, ``robust-ac-diagnose``)
and their helpers. It imports the library; the library never imports it."""
