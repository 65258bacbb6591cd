# The fit library against analytic objectives (fit.hpp), and the ranks layer in one process.
aosat_add_test(fit_tests SOURCES fit_test.cpp objective_test.cpp plan_test.cpp LIBS aosat_fit)
