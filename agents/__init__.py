"""Controllers' evaluation and SB3 training for towfish_env (training, evaluation, CLI)."""
