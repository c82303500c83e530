"""Offline training on JAX + optax, one package for both networks.

Data: the mocap dataset (``dataset``, ``split``, ``body``); models (``models``: MLP, GRU,
quaternion heads); losses (``losses``: geodesic rotation angle, positions through forward
kinematics, contact cross-entropy); the loop (``fit``: optax AdamW, cosine schedule,
checkpoints, best-on-validation; ``sequences``: motions cut into burn-in chunks for stateful
models); the trained weights as numpy (``mlp``); ONNX export and
its checks (``export``).  The networks: ``ik`` (upper-body IK, `virtooair train ik`) and
``learned_legs`` (the learned lower body, `virtooair train legs`).  JAX is imported through
``jaxenv``, which pins it to one CPU thread (reproducible, and polite to the test suite)."""
