"""Motion-generator design: transverse linearization, the MathematicalProgram/IPOPT
optimization of h(theta) (thesis sec 5.4) and the Toppra time-optimal baseline."""
