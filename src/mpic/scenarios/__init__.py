"""The paper's scenarios: configs, closed-loop runner, metrics, plots, report."""
