"""Model-agnostic numerics: settings and states, IPOPT, KKT activity, Newton steps, the predictor, sparse orders, kept LU factors, threads, compiled code."""
