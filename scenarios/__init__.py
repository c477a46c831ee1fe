"""The shipped scenarios, as package data: ``twosr simulate heart_1`` finds ``heart_1.yaml`` here
(``twosr_drake.scenario.scenario_path``)."""
