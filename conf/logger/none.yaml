# No logger (plots and eval.json are still written).
