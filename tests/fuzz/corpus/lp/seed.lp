3
image01.jpg 0.205 -0.237 0.9495
image02.jpg	0.452 -0.403 0.796  
image03.jpg 0 0 2
