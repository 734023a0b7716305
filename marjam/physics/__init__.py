"""The paper's physical models, one function per equation, pure and vectorised over a leading
batch axis: channels and rates, UAV flight and propulsion energy, Eve motion, the vessel, the
reward; `slot`, one slot's received powers, rates, secrecy and reward composed from them (the step
kernel and the upper bound both call it); and `autograd`, the same compiled formulas evaluated on
torch for gradients."""
