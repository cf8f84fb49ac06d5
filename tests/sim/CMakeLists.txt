stealthcov_add_test(test_simulation SOURCES test_simulation.cpp LIBS stealthcov_sim)
stealthcov_add_test(test_random_missions SOURCES test_random_missions.cpp LIBS stealthcov_sim)
# Counting allocations interposes malloc, which a sanitizer's allocator owns: not in those builds.
if(NOT STEALTHCOV_SANITIZE)
  stealthcov_add_test(test_step_allocations SOURCES test_step_allocations.cpp LIBS stealthcov_sim)
endif()
