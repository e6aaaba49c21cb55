# nav, slam and vision for the closed-loop trials (trial.cpp): sim is last in the layer order.
wayfinder_layer(sim DEPS wayfinder::map wayfinder::io wayfinder::nav wayfinder::slam wayfinder::vision
                opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
