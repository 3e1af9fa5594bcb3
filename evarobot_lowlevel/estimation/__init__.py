"""Online estimation of payload mass, inertia J_t and CoM offset d: the paper's RLS and a robust IV."""
