# Running MSDV of a run, published by the MSDV monitor.
std_msgs/Header header
float64 duration_s        # exposure duration integrated so far [s]
MsdvAxis[] axes
float64 msdv_total        # (sum k_i^2 MSDV_i^2)^(1/2)
uint64 samples            # samples accepted
uint64 rejected_samples   # samples rejected (NaN/inf, time going backwards)
uint32 restarts           # filter restarts after gaps in the input
