"""The example sweep files, as package data: ``twosr sweep noise_seeds`` finds
``noise_seeds.yaml`` here (``twosr_drake.diagrams.sweep.sweep_path``)."""
