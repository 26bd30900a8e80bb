# Progress of one robot's FastSLAM node: its report that it finished a step. In synchronous runs
# the simulator (or bag player) advances to step k + 1 only after every robot reported step k
# here (the lockstep handshake). Health for monitors is on /diagnostics.

std_msgs/Header header
string robot_id
uint64 step                        # last step fully processed (update done, fused estimates applied)
uint64 steps_processed             # number of steps processed since start
uint32 particles                   # particle count N
float64 effective_sample_size      # 1 / sum(w^2) after the update, before resampling; in [1, N]
bool resampled                     # resampling took place in the last step
uint32 landmarks_mapped            # landmarks in this robot's map
uint64 fused_estimates_applied     # landmark estimates from the broker applied since start
uint64 degenerate_weight_recoveries  # times all weights underflowed and were reset to uniform
uint64 broker_wait_timeouts        # steps that went on without fused estimates (broker silent)
float64 fusion_round_trip_ms       # wall time from sending this step's estimates to applying the
                                   # broker's answer; 0 when the step did not wait for the broker.
                                   # Free-running (no step waits): the longest such time of the
                                   # steps answered since the previous status (a fused map of a
                                   # step answers it and those before), 0 if none
float64 observation_noise_factor   # factor on every observation's covariance in use (1: as told;
                                   # learned from re-sighted landmarks with learn_noise)
float64 motion_noise_factor        # factor on the motion noise R(u) in use (likewise)
string[] rejected_reasons          # kind of rejected input, e.g. "observation_non_finite"
uint64[] rejected_counts           # how many inputs of the matching kind were rejected since start:
                                   # messages, or single entries dropped from observation sets
