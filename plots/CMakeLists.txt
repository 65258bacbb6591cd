# Charts into PNG files (line/scatter panels, bands, legends, heat strips), drawn with OpenCV:
# why OpenCV, in include/aosat/plots/chart.hpp. Plain data in; knows no product format.
add_library(aosat_plots src/chart.cpp)
target_include_directories(aosat_plots PUBLIC include ${OpenCV_INCLUDE_DIRS} PRIVATE src)
target_link_libraries(aosat_plots PUBLIC opencv_core PRIVATE opencv_imgproc opencv_imgcodecs)
