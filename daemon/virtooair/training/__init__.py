"""Offline training (numpy): the mocap dataset (``dataset``), the MLP and its optimiser
(``network``, ``train``), ONNX export (``export``) and the whole `virtooair train ik` run
(``run``: data → variants → ONNX → checks → best-on-validation shipped to models/)."""
