# Accepted and rejected sample counts of one input, rejections per reason.

# Samples accepted into the filter.
uint64 accepted
# Rejected: NaN or infinite value.
uint64 non_finite
# Rejected: same stamp as an earlier sample.
uint64 duplicate
# Rejected: stamp earlier than the latest accepted sample.
uint64 backwards
# Rejected: stamp older than the history buffer.
uint64 out_of_buffer
# Rejected: no INS sample close enough in time to pair with.
uint64 ins_gap
# Rejected: innovation outlier gate.
uint64 outlier
# Rejected: input queue full.
uint64 overflow
# Rejected: message could not be decoded.
uint64 decode_error
