find_package(PkgConfig REQUIRED)
pkg_check_modules(TESSERACT REQUIRED IMPORTED_TARGET tesseract lept)
# Tesseract's OpenMP loops are kept on the calling thread (door_sign.cpp).
find_package(OpenMP REQUIRED COMPONENTS CXX)
wayfinder_layer(vision
  DEPS wayfinder::io opencv_core opencv_imgproc opencv_features2d opencv_video opencv_objdetect
       opencv_ml opencv_calib3d opencv_line_descriptor
  PRIVATE_DEPS PkgConfig::TESSERACT OpenMP::OpenMP_CXX)
