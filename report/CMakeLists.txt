# The static report of a pass product (`aosat report`): HTML + PNG figures, read through
# products/, drawn with plots/ and OpenCV. docs/report.md.
add_library(aosat_report src/report.cpp src/html.cpp src/series_prep.cpp src/twin_figure.cpp)
target_include_directories(aosat_report PUBLIC include PRIVATE src)
target_link_libraries(aosat_report PUBLIC aosat_plots aosat_products
                      PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
