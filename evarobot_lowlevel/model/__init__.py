"""Plant model: DC motors through gearboxes driving a nonholonomic body that carries a payload."""
