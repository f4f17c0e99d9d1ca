"""Statistical reporting of ``homing-train``'s job folders: ``homing-report`` (:mod:`.cli`).

It reads what training wrote (CSVs, JSON, ``.hydra/config.yaml``) and never imports the
training loop, TorchRL or MuJoCo. Training never imports this package; what both need lives in
small modules of :mod:`torch_homing.trainers` (:mod:`.labels`, :mod:`.final`, :mod:`.stats`,
:mod:`.plots`, :mod:`.adapters`, :mod:`.metrics`' columns). ``tests/test_layers.py`` checks it.
"""
