//! Dormand–Prince 5(4): every check of this method is one it shares with the others, in the tables
//! of `methods` (order 5 with fixed steps, the dense output's local order and its exact ends,
//! the error against the tolerance with the rhs count `2 + 6·attempts`, `y' = −y` along an adaptive
//! run, the observer stopping, step size underflow, non-finite states, too many steps, errors of
//! the right-hand side and of the projection, invalid input), and in `integrators`.
