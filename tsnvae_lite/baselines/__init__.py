"""The baselines TS-NVAE is compared with: CFIL and its grasp-compensated variants."""
