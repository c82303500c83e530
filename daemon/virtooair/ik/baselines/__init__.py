"""The paper's comparison solvers (Table 1): analytic Limb, FABRIK and a reference numpy CCD.
Not on the live path; `virtooair eval ik` and the tests compare the live solver against them."""
