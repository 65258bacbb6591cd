# Tests of plots/: one file per unit.
aosat_add_test(plots_chart_tests SOURCES chart_test.cpp LIBS aosat_plots opencv_imgcodecs)
