"""The jobs that run the whole loop with real console scripts: `swinplus-pipeline` (`pipeline/`),
`swinplus-table4` (`table4/`), the held-out accuracy (`validation`) and the hub push (`hub`, `swinplus-push`),
with what they share: the command lines (`commands`), the console (`console`), the recipes (`recipes`),
the run folder (`run_folder`) and the report (`report`)."""
