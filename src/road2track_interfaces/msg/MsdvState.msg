# Running MSDV of a run, published by the MSDV monitor.
std_msgs/Header header
float64 duration_s        # exposure duration integrated so far [s]
MsdvAxis[] axes
float64 msdv_total        # (sum k_i^2 MSDV_i^2)^(1/2)
uint64 samples            # samples accepted
uint64 rejected_samples   # samples rejected (NaN/inf, time going backwards)
uint32 restarts           # filter restarts after gaps in the input
bool valid                # false while integration is stopped (e.g. wrong input rate); see status
string status             # empty when valid, else why the values are not being updated
float64 vomiting_incidence_pct  # ISO 2631-1 Annex D, K_m * MSDV_z [%]; NaN without a z axis
