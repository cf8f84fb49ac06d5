stealthcov_add_test(test_qp SOURCES test_qp.cpp LIBS stealthcov_qp)
