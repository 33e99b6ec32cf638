"""`swinplus-pipeline`, the main job: its CLI (`cli`) and its stages, in order: `record_stages`,
`train_stages`, `evaluate_stages`, `report_stage`."""
